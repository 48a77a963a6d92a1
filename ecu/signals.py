"""Measured and desired wheel acceleration, and the load-torque estimate, in integers.

Pure functions over raw values and :class:`~ecu.calibration.Calibration` constants.

* Measured acceleration y: the difference of the wheel-speed sum (FL + FR raw, 0.00125 rad/s)
  across a fixed 40 ms window, times a Q8 constant. A window difference is the plain FIR
  differentiator: its noise is one LSB over 40 ms (0.031 rad/s^2, 0.01 m/s^2), its lag half
  the window (20 ms, 19 degrees of the 2.6 Hz shuffle). A 10 ms difference is 4x noisier; an
  IIR on top would add lag the I-loop (pole at -22 1/s) does not tolerate well.
* Load torque Tt (Eq. 17, signs corrected: every term resists motion) = rolling + aero + grade,
  from wheel speed and the gradient sensor; sin(beta) ~ beta (0.2 % at 0.1 rad, 4 % at 0.5 rad).
* Desired acceleration u = Gf*Tf - Gt*Tt (Eq. 33), DC gains of the design model per gear.
"""

from __future__ import annotations

from ecu.calibration import Calibration, GearCal
from ecu.fixed import clamp, mul_shift_round, sat_s32

__all__ = ["ACCEL_LIMIT", "desired_accel", "load_torque_cnm", "measured_accel"]

#: |acceleration| bound, mrad/s^2: 32.767 rad/s^2 (10 m/s^2 at the wheel), the DBC range
ACCEL_LIMIT = 32767
_WHEEL_DIFF_LIMIT = 32767  # wheel-sum LSBs over the window: 41 rad/s in 40 ms


def measured_accel(wheel_sum_now: int, wheel_sum_window_ago: int, cal: Calibration) -> int:
    """y in mrad/s^2 from two wheel-speed sums ``accel_window_steps`` apart."""
    diff = clamp(wheel_sum_now - wheel_sum_window_ago, -_WHEEL_DIFF_LIMIT, _WHEEL_DIFF_LIMIT)
    return clamp(mul_shift_round(diff, cal.accel_gain_q8, 8), -ACCEL_LIMIT, ACCEL_LIMIT)


def load_torque_cnm(wheel_sum: int, grade_raw: int, cal: Calibration) -> int:
    """Tt in cNm: rolling + aero (wheel speed squared) + grade."""
    w = clamp(wheel_sum, 0, 131070)
    aero = mul_shift_round(w * w, cal.aero_q40, 40)  # w*w < 2**35: int64 intermediate
    grade = mul_shift_round(grade_raw, cal.grade_q8, 8)
    return sat_s32(cal.rolling_torque_cnm + aero + grade)


def desired_accel(engine_torque_cnm: int, load_cnm: int, gear: GearCal) -> int:
    """u in mrad/s^2 (Eq. 33)."""
    u = mul_shift_round(engine_torque_cnm, gear.gf_q16, 16) - mul_shift_round(
        load_cnm, gear.gt_q16, 16)
    return clamp(u, -ACCEL_LIMIT, ACCEL_LIMIT)
