"""Fixed-point operations of the ECU core, named by width, with explicit rounding.

Python ints are unbounded, so every operation here states the width it models and saturates
to it; C's ``/`` truncates and Python's ``//`` and ``>>`` floor, so the one rounding rule used
is spelled out per function. The core uses only these and ``+ - *`` on ints.

Widths: state and outputs are int32. A product of two int32 values may need 63 bits: the
``mul_shift`` family documents it as an int64 intermediate (``|a*b| < 2**62`` is asserted in the
tests for every call the core makes) and saturates its result back to int32.
"""

from __future__ import annotations

__all__ = ["INT32_MAX", "INT32_MIN", "INT64_MAX", "clamp", "mul_shift_round", "sat_s32"]

INT32_MAX = (1 << 31) - 1
INT32_MIN = -(1 << 31)
INT64_MAX = (1 << 63) - 1


def sat_s32(x: int) -> int:
    """Saturate to int32."""
    if x > INT32_MAX:
        return INT32_MAX
    if x < INT32_MIN:
        return INT32_MIN
    return x


def clamp(x: int, lo: int, hi: int) -> int:
    """``x`` limited to ``[lo, hi]`` (lo <= hi)."""
    return lo if x < lo else hi if x > hi else x


def mul_shift_round(a: int, b: int, shift: int) -> int:
    """``round(a*b / 2**shift)`` with ties away from zero, saturated to int32.

    The product is an int64 intermediate. Symmetric rounding (not floor) so a negative error
    integrates exactly like a positive one: ``mul_shift_round(-3, 1, 1) == -2`` and
    ``mul_shift_round(3, 1, 1) == 2``.
    """
    p = a * b
    if shift == 0:
        return sat_s32(p)
    half = 1 << (shift - 1)
    if p >= 0:
        return sat_s32((p + half) >> shift)
    return sat_s32(-((-p + half) >> shift))
