"""What a calibration may hold: every value's accepted range and why (:data:`LIMITS`), and
:func:`check`, which refuses the first value outside it by name. "Accepted" is what the core's
guarantees are stated for: its integers stay in range (the C twin's int64 intermediates below
2**62) and relock is bounded (``tests/ecu/test_relock_bound.py``)."""

from __future__ import annotations

from dataclasses import fields
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ecu.calibration import Calibration

__all__ = ["IDLE_FLOOR_UNM", "LIMITS", "SUPPORTED_PERIODS_US", "TC_MAX_UNM", "CalibrationError",
           "check", "check_choices"]


class CalibrationError(ValueError):
    """A calibration value or file is not what is expected."""


#: task periods the ECU is calibrated and tested for (us): the paper's 10 ms, and 5 ms (the
#: 40 ms acceleration window and every per-step constant are whole steps at both)
SUPPORTED_PERIODS_US = (5000, 10000)


#: the range (inclusive) of each value a calibration may hold, and why; a field not listed
#: must lie in 0 .. 2**31 - 1 (it is a count, a rate or a Q-format factor). These are what
#: "accepted" means: every calibration inside them keeps the core's integers in range and
#: relocks within reengage_timeout_steps plus the ramp to full clamp (tested)
LIMITS: dict[str, tuple[int, int, str]] = {
    "gain_tip_in": (0, 20_000, "0 to 2000 N m s/rad"),
    "gain_backlash": (0, 20_000, "0 to 2000 N m s/rad"),
    "gain_tip_out": (0, 20_000, "0 to 2000 N m s/rad"),
    "gain_max": (0, 65_534, "at most ControllerGain's 6553.4 N m s/rad"),
    "sched_nobl_k0": (0, 20_000, "0 to 2000 N m s/rad"),
    "sched_bl_k0": (0, 20_000, "0 to 2000 N m s/rad"),
    "schedule": (0, 1, "0 constant or 1 the paper's programmes"),
    "gain_form": (0, 1, "0 inside or 1 after"),
    "law": (0, 1, "0 paper or 1 feed-forward"),
    "clamp_max_raw": (1, 65_534, "the DBC's ClampForceReq range (0xFFFF is invalid)"),
    "clamp_per_unm_q32": (1, (1 << 31) - 1, "a positive 0.1 N per uNm factor"),
    # the histories are fixed arrays in C (ECU_HIST_MAX = 64 samples)
    "accel_window_steps": (1, 32, "a window of 1 to 32 periods"),
    "pedal_window_steps": (1, 16, "a window of 1 to 16 periods"),
    "debounce_steps": (1, 15, "1 to 15 windows"),
    "control_steps": (1, 100_000, "at least one period of control"),
    "reengage_du_rate": (1, 32_767, "a rise of at least 0.001 rad/s^2 per period"),
    "lock_confirm_steps": (1, 1_000, "at least one period inside the lock band"),
    "clamp_ramp_raw": (1, 65_534, "a ramp that moves (0.1 N per period or more)"),
    "reengage_escalate_steps": (1, 100_000, "at least one period"),
    "reengage_timeout_steps": (1, 100_000, "at most 1000 s at 10 ms: relock stays bounded"),
    "idle_offset_unm": (0, 200_000_000, "0 to 200 N m"),
    "slip_kp_unm": (0, 1_000_000, "0 to 1 N m per slip LSB"),
    "slip_target_raw": (0, 32_767, "a slip magnitude"),
    "aero_q40": (0, 1 << 27, "100x the car's drag: (wheel sum)^2 * it stays below 2**62"),
    "ff_start_q8": (0, 256, "0 to 1.0 of the carried torque"),
    "ff_start_tip_out_q8": (0, 256, "0 to 1.0 of the carried torque"),
    "tip_out_margin_q8": (0, 256, "0 to 1.0 of the locked torque"),
    "ff_ramp_q16": (1, 65_536, "a ramp of 1 to 65536 periods"),
    "ff_rise_unm": (0, 1_000_000_000, "0 (the ramp) to 1000 N m per period"),
    "ff_ramp_tip_out_q16": (1, 65_536, "a ramp of 1 to 65536 periods"),
    "slip_release_q16": (1, 65_536, "a fall of 1 to 65536 periods"),
    "slip_push_max_q8": (0, 256, "0 (no limit) to 1.0 of the feed-forward torque"),
    "slip_push_ahead_q8": (0, 256, "0 (slip_push_max_q8) to 1.0 of the feed-forward torque"),
    "control_knee_cnm": (0, 100_000, "0 to 1000 N m of engine torque step"),
    "control_cnm_per_step": (0, 100_000, "0 (off) to 1000 N m of step per period"),
    "control_min_steps": (0, 100_000, "0 to 1000 s at 10 ms"),
    "actuator_kf_q8": (0, 1024, "0 (open loop) to 4.0: above it the nominal actuator rings"),
    "servo_gate_q8": (0, 256, "0 (never) to 1.0 (any actuator that lags at all)"),
    "servo_evidence_raw": (0, 65_535, "0 to a full clamp's travel"),
    "close_rate_control_raw": (0, 32_767, "0 (off) to a slip magnitude per period"),
    "close_rate_reengage_raw": (0, 32_767, "0 (off) to a slip magnitude per period"),
    "close_rate_rise_q8": (0, 1 << 16, "0 to 256 slip LSB per period per period"),
    "close_plan_steps": (0, 100_000, "0 (off) to 1000 s at 10 ms"),
    "close_start_steps": (0, 100_000, "0 to 1000 s at 10 ms"),
    "close_up_steps": (0, 100_000, "0 to 1000 s at 10 ms"),
    "close_land_steps": (0, 100_000, "0 to 1000 s at 10 ms"),
    "close_du_slew_steps": (0, 100_000, "0 (at once) to 1000 s at 10 ms"),
    "close_slow_excess_q12": (0, 4_096, "0 (off) to 1.0 of the engine torque's step"),
    "close_plan_slow_steps": (0, 100_000, "0 (off) to 1000 s at 10 ms"),
    "close_slow_q8": (0, 256, "0 (never) to 1.0 of its error per period"),
    "close_slow_from_q8": (0, 256, "0 (none) to 1.0 of its error per period"),
    "close_weak_excess_q12": (0, 4_096, "0 (off) to 1.0 of the engine torque's step"),
    "close_weak_span_q12": (0, 4_096, "0 (off) to a factor of 2.0"),
    "close_kp_unm": (0, 1_000_000, "0 to 38 N m per rad/s: e * it stays below 2**35"),
    "close_kp_quick_unm": (0, 1_000_000, "0 to 38 N m per rad/s: e * it stays below 2**35"),
    "close_quick_lag_q8": (0, 256, "0 (off) to 1.0 of the way per period (no lag)"),
    "close_quick_q8": (0, 256, "0 (never) to 1.0 of its error per period"),
    "lock_exact_raw": (0, 32_767, "a slip magnitude"),
    "lock_settle_steps": (0, 255, "0 (off) to 255 periods, where the lock count saturates"),
    # a share of the way to the period's estimate: 256 lands on it, more would pass it
    "friction_rate_q8": (0, 256, "0 (off) to 256: at most all the way to the estimate per period"),
    "friction_slip_min_raw": (1, 32_767, "a slip magnitude of at least 1 LSB"),
    "friction_stribeck_q16": (0, 1 << 20, "0 to 16 Q12 LSB of the factor per slip LSB"),
    "friction_deadband_q12": (0, 1_229, "0 to 0.3 of the factor"),
    "friction_hedge_q12": (2_867, 4_096, "0.7 to 1.0 (none) of the factor"),
    "idle_form": (0, 1, "0 (margin x carried + offset) or 1 (the larger of the two)"),
    "tip_out_debounce_steps": (0, 255, "0 (debounce_steps) to 255 windows"),
    "backlash_accel_threshold": (-32_767, 32_767, "an acceleration in mrad/s^2"),
    "grade_q8": (-(1 << 31) + 1, (1 << 31) - 1, "a torque per gradient LSB"),
}
IDLE_FLOOR_UNM = 2_000_000  # 2 N m above the margin (20 LSB of the EMS torque): the
# torque-following clamp's floor over the carried-torque estimate's quantisation, so an idle
# clutch never sits at the edge of slip (the tuner searches 2 to 40 N m)
TC_MAX_UNM = 1_000_000_000  # 1000 N m: far above any clutch capacity, far below int32


def check(cal: Calibration) -> None:
    """Raise :class:`CalibrationError` naming the first value outside :data:`LIMITS`."""
    if cal.task_period_us not in SUPPORTED_PERIODS_US:
        raise CalibrationError(f"calibration task_period_us = {cal.task_period_us}: expected "
                               f"{' or '.join(map(str, SUPPORTED_PERIODS_US))}")
    for f in fields(cal):
        if f.name in ("gears", "vehicle", "task_period_us"):
            continue
        val = getattr(cal, f.name)
        lo, hi, why = LIMITS.get(f.name, (0, (1 << 31) - 1, "0 to 2**31 - 1"))
        if not isinstance(val, int) or isinstance(val, bool) or not lo <= val <= hi:
            raise CalibrationError(f"calibration {f.name} = {val!r}: expected {lo} to {hi} "
                                   f"({why})")
    if cal.idle_margin_q8 and not (256 <= cal.idle_margin_q8 <= 1024
                                   and cal.idle_offset_unm >= IDLE_FLOOR_UNM):
        raise CalibrationError(
            f"calibration idle_margin_q8 = {cal.idle_margin_q8}, idle_offset_unm = "
            f"{cal.idle_offset_unm}: expected 0 (full clamp at idle), or 256 to 1024 with an "
            f"offset of at least {IDLE_FLOOR_UNM} (2 N m)")
    for g in cal.gears:
        if not 0 <= g.gear <= 14 or min(g.gf_q16, g.gt_q16, g.ifn_q8, g.jwn_q8) < 0 \
                or not 0 <= g.gain_scale_q8 <= 4096 or not 0 <= g.slip_scale_q8 <= 4096 \
                or not 0 <= g.slip_target_q8 <= 256 or not 1 <= g.slip_release_q8 <= 1024 \
                or not 0 <= g.control_cut_q8 <= 1024 or not 0 <= g.tip_out_start_q8 <= 256 \
                or not 1 <= g.tip_out_ramp_q8 <= 4096 or not 0 <= g.close_du_q8 <= 1024 \
                or not 1 <= g.close_j_q8 <= 256 or not 0 <= g.close_up_q8 <= 1024:
            raise CalibrationError(f"calibration gear {g.gear}: expected a gear 0 to 14, "
                                   f"non-negative gains, factors of 0 to 16.0, a slip "
                                   f"target share of 0 to 1.0, its fall's factor of 1/256 "
                                   f"to 4.0, a control cut's of 0 to 4.0, a tip-out start's "
                                   f"of 0 to 1.0, its ramp's of 1/256 to 16.0, a "
                                   f"planned closing's share of the offset of 0 to 4.0, "
                                   f"a slip inertia share of 1/256 to 1.0 and a rise's "
                                   f"factor of 0 to 4.0")


def check_choices(task_period_s: float, schedule: str, gain_form: str) -> None:
    """The choices :func:`ecu.calibration.calibrate` takes, or a CalibrationError."""
    us = task_period_s * 1e6
    if round(us) not in SUPPORTED_PERIODS_US or abs(round(us) - us) > 1e-6:
        raise CalibrationError(f"task period {task_period_s * 1e3:g} ms: expected "
                               f"{' or '.join(f'{p // 1000}' for p in SUPPORTED_PERIODS_US)} ms")
    if schedule not in ("paper", "constant"):
        raise CalibrationError(f"schedule {schedule!r}: expected paper or constant")
    if gain_form not in ("after", "inside"):
        raise CalibrationError(f"gain_form {gain_form!r}: expected after or inside")
