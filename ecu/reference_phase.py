"""The float twin's length of an event's control phase (:func:`ecu.controller.control_steps_for`),
its limit on the micro-slip push (:func:`ecu.controller.slip_push`), its feed-forward start
and ramp per gear and its idle clamp's torque, in physical units, for :mod:`ecu.reference`."""

from __future__ import annotations

import math

from ecu.calibration import IDLE_LARGER, Calibration
from ecu.limits import IDLE_FLOOR_UNM
from ecu.modes import TIP_OUT
from ecu.units import UNM

__all__ = ["control_periods", "feedforward_ramp", "feedforward_start", "idle_torque_nm",
           "slip_push_nm"]


def control_periods(cal: Calibration, event_mode: int, torque_step_nm: float,
                    gear_raw: int = -1) -> int:
    """Periods of control before re-engaging: ``control_steps``, a period fewer per
    ``control_cnm_per_step`` of a tip-in's engine torque step (N m) above the knee, at most
    ``control_steps - control_min_steps`` fewer, both times the gear's (``gear_raw``) factor."""
    if cal.control_cnm_per_step <= 0 or event_mode == TIP_OUT:
        return cal.control_steps
    gear = cal.gear(gear_raw)
    factor = (gear.control_cut_q8 if gear is not None else 256) / 256.0
    excess_cnm = max(0.0, torque_step_nm * 100.0 - cal.control_knee_cnm)
    # half up, as the integer core's mul_shift_round (round() would go to the even one)
    most = min(math.floor(max(0, cal.control_steps - cal.control_min_steps) * factor + 0.5),
               cal.control_steps)
    return cal.control_steps - min(int(excess_cnm * factor // cal.control_cnm_per_step), most)


def slip_push_nm(cal: Calibration, push_nm: float, feedforward_nm: float, ahead: bool) -> float:
    """The micro-slip push (N m) at most its share of the feed-forward torque: the share
    ``slip_push_ahead_q8`` (if not 0) when ``ahead`` (a tip-in whose car is above its
    desired acceleration, with an actuator not known to be slow), else
    ``slip_push_max_q8``; 0 is no limit."""
    share = cal.slip_push_ahead_q8 if ahead and cal.slip_push_ahead_q8 > 0 \
        else cal.slip_push_max_q8
    if share <= 0 or push_nm <= 0:
        return push_nm
    return min(push_nm, max(feedforward_nm, 0.0) * share / 256.0)


def feedforward_start(cal: Calibration, event_mode: int, gear_raw: int) -> float:
    """The share (Q8) of the carried torque an event's clutch drops to: ``ff_start_q8``, at a
    tip-out ``ff_start_tip_out_q8`` times the gear's ``tip_out_start_q8``."""
    gear = cal.gear(gear_raw)
    if event_mode != TIP_OUT:
        return float(cal.ff_start_q8)
    return cal.ff_start_tip_out_q8 * (gear.tip_out_start_q8 if gear is not None else 256) / 256.0


def feedforward_ramp(cal: Calibration, event_mode: int, gear_raw: int) -> float:
    """The feed-forward ramp's rate (of its span per period, Q16): ``ff_ramp_q16``, at a
    tip-out ``ff_ramp_tip_out_q16`` times the gear's ``tip_out_ramp_q8``, at least 1."""
    gear = cal.gear(gear_raw)
    if event_mode != TIP_OUT:
        return float(cal.ff_ramp_q16)
    factor = (gear.tip_out_ramp_q8 if gear is not None else 256) / 256.0
    return max(1.0, cal.ff_ramp_tip_out_q16 * factor)


def idle_torque_nm(cal: Calibration, carried_nm: float) -> float:
    """The torque the idle clamp is for (:func:`ecu.controller.idle_clamp`): the carried
    torque times the margin plus the offset, or (IDLE_LARGER) the larger of the two."""
    scaled = carried_nm * cal.idle_margin_q8 / 256.0
    if cal.idle_form == IDLE_LARGER:
        return max(scaled + IDLE_FLOOR_UNM * UNM, carried_nm + cal.idle_offset_unm * UNM)
    return scaled + cal.idle_offset_unm * UNM
