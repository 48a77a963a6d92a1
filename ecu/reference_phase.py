"""The float twin's length of an event's control phase (:func:`ecu.controller.control_steps_for`),
its limit on the micro-slip push (:func:`ecu.controller.slip_push`), its feed-forward start,
rise and ramp per gear, its idle clamp's torque, its closing-rate limit and its planned closing
(:func:`ecu.controller.closing_plan`), in physical units, for :mod:`ecu.reference`."""

from __future__ import annotations

import math

from ecu.calibration import IDLE_LARGER, Calibration, GearCal
from ecu.limits import IDLE_FLOOR_UNM
from ecu.modes import TIP_OUT
from ecu.units import CLAMP_LSB_N, SLIP_LSB_RAD_S, UNM

__all__ = ["closing_plan", "closing_too_fast", "control_periods", "feedforward_along",
           "feedforward_ramp", "feedforward_start", "gear_factors", "idle_torque_nm",
           "lock_confirmed", "offset_share", "plan_periods", "planned_push", "quick_actuator",
           "quick_lag", "behind_torque", "rise_periods", "slip_push_nm", "slow_for_plan",
           "slow_share"]


def control_periods(cal: Calibration, event_mode: int, torque_step_nm: float,
                    gear_raw: int = -1) -> int:
    """Periods of control before re-engaging: ``control_steps``, a period fewer per
    ``control_cnm_per_step`` of a tip-in's engine torque step (N m) above the knee, at most
    ``control_steps - control_min_steps`` fewer, both times the gear's (``gear_raw``) factor."""
    if event_mode != TIP_OUT and cal.close_plan_steps > 0:
        return cal.close_start_steps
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


def feedforward_along(cal: Calibration, event_mode: int, event_steps: int, gear_raw: int,
                      start_nm: float, target_nm: float) -> float:
    """The feed-forward torque (N m) ``event_steps`` into the event: a tip-in's rises by at
    most ``ff_rise_unm`` per period, the rest move by the ramp's share of the span."""
    if cal.ff_rise_unm > 0 and event_mode != TIP_OUT:
        return min(target_nm, start_nm + cal.ff_rise_unm * UNM * event_steps)
    share = event_steps * feedforward_ramp(cal, event_mode, gear_raw) / 65536.0
    return start_nm + (target_nm - start_nm) * min(max(share, 0.0), 1.0)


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


def closing_too_fast(cal: Calibration, slip_prev_raw: int, slip_raw: int,
                     reengage_steps: int | None, dt_s: float) -> bool:
    """The slip's magnitude falls faster than the limit (rad/s^2; none at 0)."""
    if reengage_steps is None:
        limit = float(cal.close_rate_control_raw)
    else:
        # a whole number of slip LSB per period: the slips it compares are whole LSB
        rise = math.floor(reengage_steps * cal.close_rate_rise_q8 / 256.0 + 0.5)
        limit = float(cal.close_rate_reengage_raw + rise) if cal.close_rate_reengage_raw > 0 \
            else 0.0
    rate = (abs(slip_prev_raw) - abs(slip_raw)) * SLIP_LSB_RAD_S / dt_s
    return limit > 0 and rate > limit * SLIP_LSB_RAD_S / dt_s + 1e-9


def rise_periods(cal: Calibration, up_share: float = 1.0) -> int:
    """The planned rate's rise: ``close_up_steps`` times the gear's share, to the nearest
    period (ties up, as :func:`ecu.planned_closing.rise_steps` rounds)."""
    return math.floor(cal.close_up_steps * up_share + 0.5)


def closing_plan(cal: Calibration, steps: int, from_raw: float, plan_steps: int,
                 up_share: float = 1.0) -> tuple[float, float]:
    """The planned slip magnitude (slip LSB) ``steps`` into the re-engagement and its fall
    (slip LSB per period): from ``from_raw`` to 0 after ``plan_steps``, the rate rising over
    :func:`rise_periods` (``up_share`` the gear's), constant, and falling to 0 over
    ``close_land_steps``."""
    n = max(plan_steps, 1)
    land = min(cal.close_land_steps, n)
    up = min(rise_periods(cal, up_share), n - land)
    rate = 2.0 * from_raw / (2 * n - land - up)  # the area under the rate is the slip
    if not 0 <= steps < n:
        return 0.0, 0.0
    if steps < up:
        return from_raw - rate * steps * steps / (2 * up), rate * steps / up
    if steps <= n - land:
        return from_raw - rate * (steps - up / 2.0), rate
    left = n - steps
    return rate * left * left / (2 * land), rate * left / land


def _moved_enough(cal: Calibration, moved_n: float) -> bool:
    return moved_n >= cal.servo_evidence_raw * CLAMP_LSB_N


def quick_actuator(cal: Calibration, moved_n: float, lag_n: float) -> bool:
    """It has moved ``servo_evidence_raw`` and more than ``close_quick_q8`` of its error per
    period (``moved_n``, ``lag_n``: its response sums, N; :func:`ecu.controller.actuator_quick`)."""
    return cal.close_quick_q8 > 0 and _moved_enough(cal, moved_n) \
        and moved_n * 256 > lag_n * cal.close_quick_q8


def slow_for_plan(cal: Calibration, moved_n: float, lag_n: float) -> bool:
    """... and less than ``close_slow_q8``: the longer plan's gate
    (:func:`ecu.planned_closing.actuator_slow`)."""
    return cal.close_slow_q8 > 0 and _moved_enough(cal, moved_n) \
        and moved_n * 256 < lag_n * cal.close_slow_q8


def slow_share(cal: Calibration, moved_n: float, lag_n: float) -> float:
    """How much of the slow actuator's longer plan (0-1; :func:`ecu.planned_closing.slow_share_q8`):
    all behind a slow one, none from ``close_slow_from_q8`` of its error per period up."""
    if slow_for_plan(cal, moved_n, lag_n):
        return 1.0
    span = cal.close_slow_from_q8 - cal.close_slow_q8
    if cal.close_slow_q8 <= 0 or span <= 0 or not _moved_enough(cal, moved_n) or lag_n <= 0:
        return 0.0
    return min(max((cal.close_slow_from_q8 - 256 * moved_n / lag_n) / span, 0.0), 1.0)


def plan_periods(cal: Calibration, entry: int, from_raw: float, step_nm: float,
                 j_share: float, slow: float = 0.0, friction: float = 1.0,
                 up_share: float = 1.0) -> int:
    """The plan's length (periods from the re-engagement, ``entry`` periods into the event):
    behind a slow actuator (``slow`` of the way: :func:`slow_share`) long enough that J
    times its rate is at most ``close_slow_excess_q12`` of the engine torque's step
    ``step_nm`` (N m); on a clutch
    found weak (the learnt factor ``friction`` above 1) its share of ``close_weak_span_q12``
    of the way to the plan whose excess is ``close_weak_excess_q12`` of it."""
    least = rise_periods(cal, up_share) + cal.close_land_steps
    plan = max(cal.close_plan_steps - entry, least)
    longest = cal.close_plan_slow_steps - entry
    if step_nm <= 0 or longest <= plan:
        return plan

    def within(share_q12: int) -> int:  # the area under the constant rate is the slip
        rate_cap = share_q12 / 4096 * step_nm / (max(cal.friction_if_unm, 1) * UNM * j_share)
        return math.ceil((2 * from_raw / rate_cap + least) / 2)

    lengths: list[float] = [plan]
    if slow > 0 and cal.close_slow_excess_q12 > 0:
        lengths.append(plan + (min(max(within(cal.close_slow_excess_q12), plan), longest)
                               - plan) * slow)
    weak = min(max((friction - 1.0) * 4096 / max(cal.close_weak_span_q12, 1), 0.0), 1.0)
    if weak > 0 and cal.close_weak_span_q12 > 0 and cal.close_weak_excess_q12 > 0:
        lengths.append(plan + (min(max(within(cal.close_weak_excess_q12), plan), longest)
                               - plan) * weak)
    return int(min(max(lengths), longest))


def quick_lag(cal: Calibration, moved_n: float, lag_n: float) -> float:
    """The P-term's lag behind an actuator quicker than the nominal one, the share of the way
    per period (1: none; :func:`ecu.planned_closing.quick_lag_q8`): 1/a = 1/c + 1 - 1/r."""
    c = cal.close_quick_lag_q8 / 256
    if c <= 0 or not _moved_enough(cal, moved_n) or moved_n * 256 <= lag_n * cal.close_quick_lag_q8:
        return 1.0
    return 1.0 / (1.0 / c + 1.0 - lag_n / moved_n)


def behind_torque(cal: Calibration, prev_nm: float, behind: float,
                  response_n: tuple[float, float]) -> float:
    """The torque on how far the slip is behind the plan (N m): close_kp per LSB behind
    (close_kp_quick behind a quick actuator), through the lag :func:`quick_lag` from last
    period's ``prev_nm`` (:func:`ecu.planned_closing.behind_torque_unm`)."""
    quick = quick_actuator(cal, *response_n)
    target = behind * (cal.close_kp_quick_unm if quick else cal.close_kp_unm) * UNM
    return prev_nm + (target - prev_nm) * quick_lag(cal, *response_n)


def planned_push(cal: Calibration, steps: int, event_steps: int, from_raw: float,
                 slip_raw: int, response_n: tuple[float, float], j_share: float = 1.0,
                 step_nm: float = 0.0, friction: float = 1.0, p_prev_nm: float = 0.0,
                 up_share: float = 1.0) -> tuple[float, float, int, float]:
    """(how far the slip is behind the plan, slip LSB; the torque above the feed-forward's,
    N m: the P-term on it (:func:`behind_torque`, from ``p_prev_nm``) plus J times the
    planned rate, J = If x ``j_share``, the gear's Jc / (If + Jc); the periods past the
    plan, negative while it runs; the P-term, N m). ``response_n``: the actuator's response
    sums (moved, lag; N); behind a slow one, or on a clutch found weak (``friction``, the
    learnt factor), the plan is longer (:func:`plan_periods`, ``step_nm`` the engine
    torque's step, N m; ``up_share``: the gear's share of the rate's rise)."""
    plan = plan_periods(cal, event_steps - steps, from_raw, step_nm, j_share,
                        slow_share(cal, *response_n), friction, up_share)
    planned, rate = closing_plan(cal, steps, from_raw, plan, up_share)
    behind = abs(slip_raw) - planned
    p_nm = behind_torque(cal, p_prev_nm, behind, response_n)
    return behind, p_nm + rate * cal.friction_if_unm * j_share * UNM, steps - plan, p_nm


def lock_confirmed(cal: Calibration, lock_count: int, slip_raw: int, late: bool = False
                   ) -> bool:
    """controller.lock_confirmed: in the lock band long enough, and near 0, settled or
    ``late`` (past the plan)."""
    if lock_count < cal.lock_confirm_steps:
        return False
    return cal.lock_settle_steps <= 0 or late or abs(slip_raw) <= cal.lock_exact_raw \
        or lock_count >= cal.lock_settle_steps


def gear_factors(gear: GearCal | None) -> tuple[float, float, float, float, float]:
    """The engaged gear's Q8 factors as floats (all 1.0 without a valid gear): the gains',
    the slip-closing integral's, the offset's share in a planned closing, J / If, and the
    planned rate's rise's."""
    if gear is None:
        return 1.0, 1.0, 1.0, 1.0, 1.0
    return (gear.gain_scale_q8 / 256.0, gear.slip_scale_q8 / 256.0, gear.close_du_q8 / 256.0,
            gear.close_j_q8 / 256.0, gear.close_up_q8 / 256.0)


def offset_share(cal: Calibration, du_share: float, late: bool, past_steps: int) -> float:
    """The re-engagement offset's share in a planned closing: the gear's ``du_share`` while
    the plan runs, rising to 1 over ``close_du_slew_steps`` once ``late`` (at once with 0)."""
    if not late:
        return du_share
    n = cal.close_du_slew_steps
    return 1.0 if n <= 0 else du_share + (1.0 - du_share) * min(max(past_steps, 0), n) / n
