"""A calibration as C: ``const ecu_cal_t NAME = {...};`` for ``ecu/c/ecu_core.h``, every value
with its unit in a comment, the gears one initialiser each (``hil calibrate --c-header``)."""

from __future__ import annotations

from dataclasses import fields

from ecu.calibration import Calibration, GearCal

__all__ = ["UNITS", "c_header"]

#: the unit (1 LSB) of every calibration value, as the core reads it
UNITS = {
    "task_period_us": "us", "accel_window_steps": "task periods",
    "accel_gain_q8": "mrad/s^2 per wheel-sum LSB, Q8", "rolling_torque_cnm": "0.01 N m",
    "aero_q40": "0.01 N m per (wheel-sum LSB)^2, Q40", "grade_q8": "0.01 N m per 1e-4 rad, Q8",
    "gain_tip_in": "0.1 N m s/rad", "gain_backlash": "0.1 N m s/rad",
    "gain_tip_out": "0.1 N m s/rad", "gain_max": "0.1 N m s/rad",
    "schedule": "0 constant, 1 the paper's programmes", "gain_form": "0 inside, 1 after",
    "sched_nobl_k0": "0.1 N m s/rad", "sched_nobl_steps": "task periods",
    "sched_nobl_slope_q8": "0.1 N m s/rad per period, Q8", "sched_bl_k0": "0.1 N m s/rad",
    "sched_bl_steps": "task periods", "sched_bl_slope_q8": "0.1 N m s/rad per period, Q8",
    "dt_q8": "task period / 10 ms, Q8", "clamp_per_unm_q32": "0.1 N per 1e-6 N m, Q32",
    "clamp_max_raw": "0.1 N", "mu_c_milli": "0.001 (friction coefficient)",
    "pedal_window_steps": "task periods", "pedal_rate_threshold_raw": "0.4 % of pedal",
    "debounce_steps": "windows", "backlash_accel_threshold": "mrad/s^2",
    "control_steps": "task periods", "tip_out_margin_q8": "fraction, Q8",
    "torque_settled_cnm": "0.01 N m per period", "torque_follow_cnm": "0.01 N m",
    "reengage_du_max": "mrad/s^2", "reengage_du_min": "mrad/s^2",
    "reengage_slip_low_raw": "0.25 rpm", "reengage_du_rate": "mrad/s^2 per period",
    "lock_slip_raw": "0.25 rpm", "lock_confirm_steps": "task periods",
    "clamp_ramp_raw": "0.1 N per period", "reengage_escalate_steps": "task periods",
    "reengage_timeout_steps": "task periods", "recover_steps": "task periods",
    "law": "0 paper, 1 feed-forward", "idle_margin_q8": "fraction, Q8 (0: full clamp)",
    "idle_offset_unm": "1e-6 N m", "ff_start_q8": "fraction, Q8",
    "ff_ramp_q16": "fraction per period, Q16", "ff_rise_unm": "1e-6 N m per period",
    "ff_start_tip_out_q8": "fraction, Q8",
    "ff_ramp_tip_out_q16": "fraction per period, Q16", "slip_target_raw": "0.25 rpm",
    "slip_kp_unm": "1e-6 N m per 0.25 rpm", "slip_release_q16": "fraction per period, Q16",
    "slip_push_max_q8": "fraction of the feed-forward torque, Q8 (0: no limit)",
    "slip_push_ahead_q8": "fraction of the feed-forward torque, Q8 (0: slip_push_max_q8)",
    "control_knee_cnm": "0.01 N m of engine torque step",
    "control_cnm_per_step": "0.01 N m of step per period less control (0: off)",
    "control_min_steps": "task periods",
    "actuator_kf_q8": "0.1 N per 0.1 N of force error, Q8 (0: open loop)",
    "servo_gate_q8": "the servo acts below this response per period, Q8 of the error",
    "servo_evidence_raw": "0.1 N the actuator must have moved before the gate opens",
    "close_rate_control_raw": "0.25 rpm per period (0: off)",
    "close_rate_reengage_raw": "0.25 rpm per period (0: off)",
    "close_rate_rise_q8": "0.25 rpm per period per period, Q8",
    "close_plan_steps": "periods after the event (0: off)", "close_start_steps": "periods",
    "close_up_steps": "periods", "close_land_steps": "periods",
    "close_du_slew_steps": "periods (0: at once)",
    "close_slow_excess_q12": "fraction of the engine torque's step, Q12 (0: off)",
    "close_plan_slow_steps": "periods after the event",
    "close_slow_q8": "fraction of the error per period, Q8 (0: never)",
    "close_slow_from_q8": "fraction of the error per period, Q8 (0: none)",
    "close_weak_excess_q12": "fraction of the engine torque's step, Q12",
    "close_weak_span_q12": "the learnt friction factor above 1, Q12 (0: off)",
    "close_kp_unm": "1e-6 N m per 0.25 rpm", "close_kp_quick_unm": "1e-6 N m per 0.25 rpm",
    "close_quick_q8": "fraction of the error per period, Q8 (0: never)",
    "close_quick_lag_q8": "fraction of the way per period, Q8 (0: off)",
    "lock_exact_raw": "0.25 rpm", "lock_settle_steps": "task periods (0: off)",
    "friction_rate_q8": "share of the way to the period's estimate, Q8 (0: off)",
    "friction_slip_min_raw": "0.25 rpm", "friction_if_unm": "1e-6 N m per 0.25 rpm per period",
    "friction_stribeck_q16": "Q12 of the factor per 0.25 rpm of slip, Q16",
    "friction_deadband_q12": "the factor's band around 1 left unapplied, Q12",
    "friction_hedge_q12": "the factor's share until an event slips, Q12 (4096: none)",
    "idle_form": "0 margin x carried + offset, 1 the larger of the two",
    "tip_out_debounce_steps": "windows (0: debounce_steps)",
}
GEAR_UNITS = {
    "gear": "GearEngaged", "gf_q16": "mrad/s^2 per 0.01 N m, Q16",
    "gt_q16": "mrad/s^2 per 0.01 N m, Q16", "ifn_q8": "1e-6 N m per mrad/s^2, Q8",
    "gain_scale_q8": "factor, Q8", "slip_scale_q8": "factor, Q8",
    "jwn_q8": "1e-6 N m per mrad/s^2, Q8", "slip_target_q8": "factor, Q8",
    "slip_release_q8": "factor, Q8", "control_cut_q8": "factor, Q8",
    "tip_out_start_q8": "factor, Q8", "tip_out_ramp_q8": "factor, Q8",
    "close_du_q8": "factor, Q8", "close_up_q8": "factor, Q8",
    "close_j_q8": "Jc / (If + Jc), Q8",
}


def _gear(g: GearCal) -> list[str]:
    return [f"            .{f.name} = {getattr(g, f.name)}, /* {GEAR_UNITS[f.name]} */"
            for f in fields(g)]


def c_header(cal: Calibration, name: str = "ECU_CAL", source: str = "") -> str:
    """The header text: an include guard, ``#include "ecu_core.h"`` and one initialiser."""
    guard = f"{name.upper()}_H"
    lines = [f"/* ECU calibration {name}, written by hil calibrate --c-header{source}.",
             " * Do not edit: change the calibration and write it again. */",
             f"#ifndef {guard}", f"#define {guard}", "", '#include "ecu_core.h"', "",
             f"static const ecu_cal_t {name} = {{"]
    for f in fields(cal):
        if f.name == "vehicle":
            continue
        if f.name == "gears":
            lines.append(f"    .n_gears = {len(cal.gears)},")
            lines.append("    .gears = {")
            for g in cal.gears:
                lines += ["        {", *_gear(g), "        },"]
            lines.append("    },")
            continue
        lines.append(f"    .{f.name} = {getattr(cal, f.name)}, /* {UNITS[f.name]} */")
    lines += ["};", "", f"#endif /* {guard} */", ""]
    return "\n".join(lines)
