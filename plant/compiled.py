"""The plant compiled to machine code with numba, from the same source as :mod:`plant.physics`.

There is no second copy of the physics: numba compiles :func:`plant.physics.step_flat` and
the helpers it calls (marked callable from compiled code with numba's ``register_jitable``,
which leaves them plain Python functions for everyone else), the per-step record
(:mod:`plant.record`) and the sensors (:mod:`plant.sensors`). What is written here is only
the loop over one ECU period's plant steps (:func:`advance_kernel`), so a Python caller pays
one call per period instead of ~10 steps of interpreted arithmetic. Results agree with the
Python path to the last bits of the math library's ``exp``/``sin``/``atan`` (bit for bit on
this machine; ``tests/plant/test_compiled.py`` holds them to 1e-12).

Compiled once per machine and physics source: the machine code is cached on disk under a
folder named by a hash of the source files it comes from (:func:`cache_dir`), so a change to
the physics can never run stale code. Which plant a run gets is :func:`use_compiled`'s
choice (``ANTISHUFFLE_PLANT``: ``auto``, ``python`` or ``compiled``; ``hil --plant ...``
sets it for a command and every process it starts); without numba the plant runs in Python.
:func:`backend_name` is what a run records (``hil run`` prints it).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dbc.codec import rounded_raw
from plant import physics
from plant.engine import torque_from_pedal_nm
from plant.physics import PlantInputs, PlantState, StepConstants, step_flat
from plant.record import step_row
from plant.sensors import sensor_phys

__all__ = ["AUTO_MIN_STEPS", "ENV_VAR", "advance_kernel", "available", "backend_name", "cache_dir",
           "constants_from_array", "sensors_kernel", "use_compiled"]

#: ``python``, ``compiled`` or ``auto`` (the default): which plant runs
ENV_VAR = "ANTISHUFFLE_PLANT"

#: ``auto`` compiles a run of at least this many plant steps (40 s simulated) in a process that
#: runs one: below it the compiled plant's start-up (importing numba and loading the machine
#: code, ~0.5 s) costs more than it saves (~11 ms per simulated second); `bench/bench_mil.py`
AUTO_MIN_STEPS = 40_000

_kernels: tuple[Callable[..., int], Callable[..., None]] | None = None


def _choice() -> str:
    value = os.environ.get(ENV_VAR, "auto").strip().lower() or "auto"
    if value not in ("auto", "python", "compiled"):
        raise ValueError(f"{ENV_VAR}={value}: expected auto, python or compiled")
    return value


def available() -> bool:
    """True when the compiled plant can be used (numba imports, not switched off)."""
    if _choice() == "python":
        return False
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def use_compiled(steps: int, many_runs: bool = False, node: bool = False) -> bool:
    """Whether a run of ``steps`` plant steps gets the compiled plant: always with
    ``ANTISHUFFLE_PLANT=compiled`` (an error without numba), never with ``python``, and by
    default where it pays: in a process that runs many runs (a study's worker), or a run of at
    least :data:`AUTO_MIN_STEPS` -- but not in a plant *node* (a rig's process): compiling
    its machine code the first time takes seconds in LLVM, during which the node would not
    answer the signals that stop it (Python runs signal handlers between bytecodes)."""
    choice = _choice()
    if choice == "compiled" and not available():
        raise ValueError(f"{ENV_VAR}=compiled: numba is not installed (pip install numba)")
    if choice == "python" or not available():
        return False
    return choice == "compiled" or (not node and (many_runs or steps >= AUTO_MIN_STEPS))


def backend_name(compiled: bool) -> str:
    """What a run's record says about its plant."""
    return "compiled (numba)" if compiled else "python"


def _sources() -> list[Path]:
    here = Path(__file__).parent
    return [here / "physics.py", here / "model.py", here / "engine.py", here / "record.py",
            here / "sensors.py",
            here.parent / "dbc" / "codec.py", Path(__file__)]


def cache_dir() -> Path:
    """Where the machine code lives: one folder per version of the sources compiled."""
    digest = hashlib.sha256()
    for path in _sources():
        digest.update(path.read_bytes())
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "antishuffle-hil" / "plant" / digest.hexdigest()[:16]


def advance_kernel() -> Callable[..., int]:
    """The compiled period loop (compiled, or loaded from the cache, on first use):
    ``kernel(x, constants, cmd_n, grade_rad, pedal_pct, k0, steps, lock_force_n, rows, gear,
    table, raw)`` returns the steps done and leaves the sensors at the end in ``raw`` (as
    :func:`sensors_kernel` with actuator status 0). ``x`` is the
    :class:`~plant.physics.PlantState` as 10 floats (updated in place), ``constants`` the
    model's :class:`~plant.physics.StepConstants` as an array, ``pedal_pct`` the run's pedal
    per plant step, ``rows`` the run's record (one row per step, :data:`plant.record.SERIES`
    columns)."""
    return _compiled()[0]


def sensors_kernel() -> Callable[..., None]:
    """The compiled sensors: ``kernel(x, constants, pedal_pct, k, gear, grade_rad, actuator_status,
    table, out)`` writes :func:`plant.sensors.sensor_phys`'s values, as raw DBC values
    saturated at their ranges (``table``: :func:`plant.sensors.sensor_table`), into ``out``."""
    return _compiled()[1]


def _compiled() -> tuple[Callable[..., int], Callable[..., None]]:
    global _kernels
    if _kernels is None:
        _kernels = _compile()
    return _kernels


def _compile() -> tuple[Callable[..., int], Callable[..., None]]:
    import numba
    from numba.extending import register_jitable

    for fn in (physics.stribeck_mu, physics.tyre_slip, physics.magic_formula_force_n,
               physics._magic_formula_slope, physics._solve, physics._actuator_force_n,
               physics._engine_torque_nm, physics._shaft_contact, physics._tyre,
               physics._resistance_n, physics._bodies, step_flat, torque_from_pedal_nm,
               step_row, sensor_phys, rounded_raw, constants_from_array, _sensors):
        register_jitable(fn)
    return _cached(numba, _advance), _cached(numba, _sensors)


def constants_from_array(a: Any) -> StepConstants:
    """The :class:`StepConstants` from its values as an array (field order): the kernels take
    the array, because numba unboxes a 34-field named tuple in ~7 us and an array in ~0.1 us."""
    return StepConstants(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10],
                         a[11], a[12], a[13], a[14], a[15], a[16], a[17], a[18], a[19], a[20],
                         a[21], a[22], a[23], a[24], a[25], a[26], a[27], a[28], a[29], a[30],
                         a[31], a[32], a[33])


def _advance(x: Any, constants: Any, cmd_n: float, grade_rad: float, pedal_pct: Any,
             k0: int, steps: int, lock_force_n: float, rows: Any, gear: int, table: Any,
             raw: Any) -> int:
    """What :func:`advance_kernel` compiles: ``PlantRunner.advance``'s loop, no Python objects
    crossing per step; then the sensors at its end (the next period's inputs, one call)."""
    c = constants_from_array(constants)
    st = PlantState(x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7] != 0.0, int(x[8]), x[9])
    done = 0
    for k in range(k0, min(k0 + steps, rows.shape[0])):
        pedal = pedal_pct[k]
        st, tr = step_flat(st, PlantInputs(torque_from_pedal_nm(pedal, c), cmd_n, grade_rad), c)
        r = step_row(st, tr, pedal, cmd_n, lock_force_n)
        for i in range(len(r)):
            rows[k, i] = r[i]
        done += 1
    x[0], x[1], x[2], x[3], x[4] = (st.t_s, st.omega_e_rad_s, st.omega_t_rad_s,
                                    st.shaft_twist_rad, st.omega_w_rad_s)
    x[5], x[6], x[7], x[8], x[9] = (st.v_m_s, st.clamp_force_n, 1.0 if st.locked else 0.0,
                                    float(st.slip_dir), st.distance_m)
    _sensors(x, constants, pedal_pct, k0 + done, gear, grade_rad, 0, table, raw)
    return done


def _sensors(x: Any, constants: Any, pedal_pct: Any, k: int, gear: int, grade_rad: float,
             actuator_status: int, table: Any, out: Any) -> None:
    """What :func:`sensors_kernel` compiles: ``PlantRunner.sensor_values`` after ``k`` steps
    (the state ``x``; the pedal now and the torque demanded over the last step)."""
    c = constants_from_array(constants)
    torque_nm = torque_from_pedal_nm(pedal_pct[max(k - 1, 0)], c)
    phys = sensor_phys(x[1], x[2], x[4], torque_nm, pedal_pct[k], x[6], x[5], gear, c.ratio,
                       grade_rad, actuator_status)
    for i in range(len(phys)):
        out[i] = rounded_raw(min(max(phys[i], table[i, 0]), table[i, 1]), table[i, 2],
                             table[i, 3])


def _cached(numba: Any, fn: Callable[..., Any]) -> Any:
    """``numba.njit(fn, cache=True)`` with the cache in :func:`cache_dir`. The one place we
    set numba's configuration (``numba.config.CACHE_DIR``, the setting behind its documented
    ``NUMBA_CACHE_DIR``) from code; restored at once, so other numba users see theirs.
    ``tests/plant/test_compiled.py`` fails if numba stops writing there. Where the folder
    cannot be made (a read-only home), the kernels compile in memory, once per process."""
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return numba.njit(fn)
    saved = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(folder)
    try:
        return numba.njit(cache=True)(fn)
    finally:
        numba.config.CACHE_DIR = saved
