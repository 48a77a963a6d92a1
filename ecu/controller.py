"""The scheduled I-controller, the clamp-force command and the re-engagement torque.

* Gain K (0.1 N m s/rad): constant per mode, or the paper's programs (Eq. 35 for a tip-in on a
  loaded driveline, Eq. 36 across backlash), counted in steps from the event, capped at
  ``gain_max``.
* I-law on e = u - y, two forms (SPEC §4): *inside*, Tc += K(t)*e*T, state in uNm; *after*,
  I += e*T and Tc = K(t)*I, state in 1e-5 rad/s so that K*I is directly uNm. Equal for a
  constant K; with a rising K only *after* raises the clutch torque by itself and closes the
  slip. Anti-windup: the integrator holds while the command is saturated and e pushes further.
* Clamp force Nc = Tc/(mu_c*r_c) (Eq. 20) within [0, full clamp].
* Re-engagement: the I-law keeps running with the desired acceleration raised by du (``du_max``
  while the slip is large, ``du_min`` on the final approach, slewed): the slightly larger clutch
  torque decelerates the engine onto the transmission speed while adding < 5 % to the car's
  acceleration, and the small final du makes the lock-up soft. Both stay above the estimator's
  bias (u is ~0.05 rad/s^2 below the true locked acceleration: measured), or the slip would
  stall. Keeping the loop closed (rather than adding a fixed
  torque) makes the closing rate immune to the load's drift. Overdue
  (``reengage_escalate_steps``), du rises without a cap, which bounds the time to lock-up.
"""

from __future__ import annotations

from ecu.calibration import FORM_GAIN_AFTER, IDLE_LARGER, SCHEDULE_PAPER, Calibration, GearCal
from ecu.fixed import clamp, mul_shift_round, sat_s32
from ecu.limits import IDLE_FLOOR_UNM, TC_MAX_UNM
from ecu.modes import TIP_IN, TIP_IN_BACKLASH, TIP_OUT
from ecu.planned_closing import actuator_quick, closing_plan

__all__ = ["INTEG_AFTER_LIMIT", "RESPONSE_SUM_MAX", "TC_MAX_UNM", "actuator_quick",
           "actuator_response", "clamp_command", "closing_plan", "closing_too_fast",
           "control_steps_for", "corrected_torque", "feedforward_along", "feedforward_ramp_q16",
           "feedforward_start_q8", "feedforward_torque", "gain", "idle_clamp", "integrate",
           "integrator_for", "locked_torque", "reengage_accel_offset", "servo_command",
           "servo_engaged", "slip_closing", "slip_error", "slip_push", "slip_scaled", "slip_torque",
           "tip_out_feedforward", "torque_from_integrator"]

INTEG_AFTER_LIMIT = 1 << 20  # 10.5 rad/s of integrated error: 1000 N m at K = 95


def gain(mode: int, steps_since_event: int, cal: Calibration, scale_q8: int = 256) -> int:
    """K for ``mode`` at ``steps_since_event`` (0 at the event), capped, times the gear's
    factor ``scale_q8`` (Q8, :attr:`GearCal.gain_scale_q8`)."""
    if cal.schedule == SCHEDULE_PAPER and mode in (TIP_IN, TIP_IN_BACKLASH):
        if mode == TIP_IN:
            k0, knee, slope_q8 = cal.sched_nobl_k0, cal.sched_nobl_steps, cal.sched_nobl_slope_q8
        else:
            k0, knee, slope_q8 = cal.sched_bl_k0, cal.sched_bl_steps, cal.sched_bl_slope_q8
        t = clamp(steps_since_event, 0, 1_000_000)
        k = k0 if t <= knee else k0 + mul_shift_round(t - knee, slope_q8, 8)
    elif mode == TIP_IN:
        k = cal.gain_tip_in
    elif mode == TIP_IN_BACKLASH:
        k = cal.gain_backlash
    elif mode == TIP_OUT:
        k = cal.gain_tip_out
    else:
        k = 0
    return mul_shift_round(clamp(k, 0, cal.gain_max), clamp(scale_q8, 0, 4096), 8)


def torque_from_integrator(integ: int, k: int, cal: Calibration) -> int:
    """Tc in uNm from the integrator state for the calibrated form."""
    if cal.gain_form == FORM_GAIN_AFTER:
        # |integ| <= 2**20 and k <= 2**15: the product is an int64 intermediate
        return clamp(integ * k, 0, TC_MAX_UNM)
    return clamp(integ, 0, TC_MAX_UNM)


def integrate(integ: int, error: int, k: int, saturated_high: bool, saturated_low: bool,
              cal: Calibration) -> int:
    """One step of the I-law. ``error`` in mrad/s^2; holds against a saturated command."""
    if (saturated_high and error > 0) or (saturated_low and error < 0):
        return integ
    if cal.gain_form == FORM_GAIN_AFTER:
        new = integ + mul_shift_round(error, cal.dt_q8, 8)  # 1e-5 rad/s per mrad/s^2 * 10 ms
        return clamp(new, -INTEG_AFTER_LIMIT, INTEG_AFTER_LIMIT)
    inc = mul_shift_round(error * k, cal.dt_q8, 8)  # |error*k| < 2**30: int64 only after *dt
    return clamp(sat_s32(integ + inc), -TC_MAX_UNM, TC_MAX_UNM)


def integrator_for(tc_unm: int, k: int, cal: Calibration) -> int:
    """Integrator state that makes gain ``k`` produce ``tc_unm`` (bumpless start).

    For the *after* form that is the largest I with K*I <= Tc, at most ``INTEG_AFTER_LIMIT``:
    found by bisection so the step needs no divide (21 multiply-compare rounds, once per
    event)."""
    if cal.gain_form != FORM_GAIN_AFTER:
        return tc_unm
    if k <= 0:
        return 0
    lo, hi = 0, INTEG_AFTER_LIMIT
    while lo < hi:
        mid = (lo + hi + 1) >> 1
        if mid * k <= tc_unm:
            lo = mid
        else:
            hi = mid - 1
    return lo


def clamp_command(tc_unm: int, cal: Calibration) -> int:
    """Nc raw (0.1 N) for a torque capacity in uNm, Eq. 20."""
    return clamp(mul_shift_round(tc_unm, cal.clamp_per_unm_q32, 32), 0, cal.clamp_max_raw)


def control_steps_for(event_mode: int, torque_step_cnm: int, cal: Calibration,
                      gear: GearCal | None = None) -> int:
    """The periods an event controls for before re-engaging: a tip-out ``control_steps``, a
    tip-in for its engine torque step (cN m, the torque now less the one before the event)
    ``control_steps`` less a period per ``control_cnm_per_step`` above ``control_knee_cnm``
    and at most ``control_steps - control_min_steps`` less (never more than
    ``control_steps``), both the cut and its most times the gear's
    :attr:`GearCal.control_cut_q8` (1st gear 1.875x: a period per 3.2 N m, to 0.49 s). The
    closing spends If x slip of angular momentum as clutch torque above the locked torque; a
    large step slips more, and its hump budget, 5 % of the step, is larger: S1 (80 N m)
    closes its 17 rad/s within 1.5 s only starting earlier, T50 (40 N m) humps if it does.
    With a planned closing (``close_plan_steps``) a tip-in controls ``close_start_steps``."""
    if event_mode != TIP_OUT and cal.close_plan_steps > 0:
        return cal.close_start_steps  # the planned closing starts after the first peak
    if cal.control_cnm_per_step <= 0 or event_mode == TIP_OUT:
        return cal.control_steps
    factor = gear.control_cut_q8 if gear is not None else 256
    excess = clamp(torque_step_cnm - cal.control_knee_cnm, 0, 1 << 24)
    most = mul_shift_round(clamp(cal.control_steps - cal.control_min_steps, 0, 1 << 20),
                           factor, 8)
    cut = excess * factor // (cal.control_cnm_per_step * 256)
    return cal.control_steps - clamp(cut, 0, clamp(most, 0, cal.control_steps))


def reengage_accel_offset(previous: int, slip_raw: int, escalate: bool,
                          cal: Calibration) -> int:
    """Next extra desired acceleration (mrad/s^2) of the re-engagement: ``du_max`` while the
    slip is large, ``du_min`` on the final approach, slewed; when ``escalate`` it keeps rising
    by the slew, uncapped."""
    rate = cal.reengage_du_rate
    if escalate:
        return clamp(previous + rate, 0, 32767)
    mag = slip_raw if slip_raw >= 0 else -slip_raw
    target = cal.reengage_du_max if mag > cal.reengage_slip_low_raw else cal.reengage_du_min
    return clamp(target, previous - rate, previous + rate)


def locked_torque(tf_cnm: int, accel: int, gear: GearCal) -> int:
    """The torque the locked clutch carries while the wheels accelerate at ``accel``
    (mrad/s^2): the engine's, less what accelerates the flywheel, Tf - If*n*a (uNm)."""
    return sat_s32(tf_cnm * 10_000 - mul_shift_round(accel, gear.ifn_q8, 8))


def feedforward_torque(tf_cnm: int, u: int, du: int, gear: GearCal) -> int:
    """The feed-forward law's clutch torque (uNm): what the locked clutch would carry at the
    desired acceleration ``u``, so the slipping clutch gives the wheels exactly ``u``, plus
    Ic/n per mrad/s^2 of the re-engagement's extra ``du``."""
    return clamp(sat_s32(locked_torque(tf_cnm, u, gear) + mul_shift_round(du, gear.jwn_q8, 8)),
                 0, TC_MAX_UNM)


def corrected_torque(feedforward_unm: int, integ: int, k: int, cal: Calibration) -> int:
    """The feed-forward plus the I-law's correction (either sign), uNm."""
    correction = integ * k if cal.gain_form == FORM_GAIN_AFTER else integ
    return clamp(feedforward_unm + correction, 0, TC_MAX_UNM)


def idle_clamp(tf_cnm: int, y: int, gear: GearCal | None, cal: Calibration) -> int:
    """The clamp (raw) while no event runs: full (the paper), or with ``idle_margin_q8`` the
    torque the locked clutch carries times the margin plus ``idle_offset_unm`` (IDLE_SUM);
    in the form IDLE_LARGER the larger of the carried torque times the margin plus 2 N m
    (the friction's spread) and the carried torque plus the offset (its rise before an
    event starts)."""
    if cal.idle_margin_q8 <= 0 or gear is None:
        return cal.clamp_max_raw
    carried = locked_torque(tf_cnm, y, gear)
    carried = carried if carried >= 0 else -carried
    scaled = mul_shift_round(carried, cal.idle_margin_q8, 8)
    torque = scaled + cal.idle_offset_unm if cal.idle_form != IDLE_LARGER else \
        max(scaled + IDLE_FLOOR_UNM, carried + cal.idle_offset_unm)
    return clamp_command(clamp(torque, 0, TC_MAX_UNM), cal)


def slip_error(slip_raw: int, reengage_steps: int | None, cal: Calibration,
               gear: GearCal | None = None) -> int:
    """How far the slip's magnitude is above the micro-slip target (slip LSB, either sign);
    the target falls to 0 over the re-engagement (``reengage_steps`` into it; None before).
    More capacity closes a slip of either sign, so both count by magnitude. The target is
    the gear's share (:attr:`GearCal.slip_target_q8`) of ``slip_target_raw``, falling at
    its factor (:attr:`GearCal.slip_release_q8`) of ``slip_release_q16``."""
    target = mul_shift_round(cal.slip_target_raw,
                             gear.slip_target_q8 if gear is not None else 256, 8)
    if reengage_steps is not None:
        rate = mul_shift_round(cal.slip_release_q16,
                               gear.slip_release_q8 if gear is not None else 256, 8)
        left = clamp(65536 - reengage_steps * rate, 0, 65536)
        target = mul_shift_round(target, left, 16)
    magnitude = slip_raw if slip_raw >= 0 else -slip_raw
    return clamp(magnitude - target, -32767, 32767)


def slip_torque(slip_raw: int, reengage_steps: int | None, cal: Calibration,
                gear: GearCal | None = None) -> int:
    """The micro-slip term (uNm, either sign): ``slip_kp_unm`` per LSB of :func:`slip_error`."""
    return sat_s32(slip_error(slip_raw, reengage_steps, cal, gear) * cal.slip_kp_unm)


def slip_push(slip_torque_unm: int, feedforward_unm: int, cal: Calibration,
              ahead: bool = False) -> int:
    """The micro-slip term in control, its push at most ``slip_push_max_q8`` (Q8; 0: no
    limit) of the feed-forward torque, or ``slip_push_ahead_q8`` (if not 0) when ``ahead``
    (a tip-in whose car accelerates above the desired acceleration, its actuator not known
    to be slow). Any torque above the feed-forward one lifts the car above the acceleration
    it will settle at (the first peak): a slip well above the target (S2 crosses the
    backlash with 30 rad/s) pushed 8.5 N m, 14 % of its torque, onto the wheels. A car that
    lags its target (heavier than the model, uphill) needs the push to hold the slip, one
    ahead of it only peaks: 3.9 % there takes T130's 1st-gear first peak from 4.3 to 1.9 %;
    a slow actuator closes late, so its larger slip would hump. Pulling back (a slip below
    the target) is not limited."""
    share = cal.slip_push_ahead_q8 if ahead and cal.slip_push_ahead_q8 > 0 \
        else cal.slip_push_max_q8
    if share <= 0 or slip_torque_unm <= 0:
        return slip_torque_unm
    limit = mul_shift_round(feedforward_unm if feedforward_unm > 0 else 0, share, 8)
    return slip_torque_unm if slip_torque_unm < limit else limit


def servo_command(target_raw: int, actual_raw: int, cal: Calibration) -> int:
    """The clamp request (raw) that drives the actuator to ``target_raw``: the target plus
    ``actuator_kf_q8`` (Q8) times the measured force's error, within [0, full clamp]. A
    first-order actuator of lag tau then follows with about tau / (1 + K) (K = 0.75: a 0.1 s
    one like 57 ms). The measurement is a period or two old, so with a near-ideal actuator
    the loop is z^2 + K = 0 and rings: :func:`servo_engaged` keeps it to slow actuators."""
    error = clamp(target_raw, 0, 65535) - clamp(actual_raw, 0, 65535)
    return clamp(target_raw + mul_shift_round(error, cal.actuator_kf_q8, 8), 0, cal.clamp_max_raw)


#: the response sums are halved together above this (0.1 N): a memory of ~1600 full-clamp
#: travels, and their products with a Q8 gate stay below 2**34
RESPONSE_SUM_MAX = 1 << 24


def actuator_response(seen_raw: int, sent_raw: int, actual_raw: int, moved_raw: int,
                      lag_raw: int) -> tuple[int, int]:
    """The actuator's response sums after one more period of an event: ``moved_raw`` adds
    how far ClampForceActual moved since ``seen_raw`` (last period's, 0.1 N; negative:
    none), ``lag_raw`` how far it was then from the request ``sent_raw``. A first-order
    actuator of lag tau behind a delay d moves about T/(tau + d) of its error per period T,
    so moved/lag estimates that, whatever the requests were."""
    if seen_raw < 0:
        return moved_raw, lag_raw
    actual = clamp(actual_raw, 0, 65535)
    moved = moved_raw + (actual - seen_raw if actual >= seen_raw else seen_raw - actual)
    error = clamp(sent_raw, 0, 65535) - seen_raw
    lag = lag_raw + (error if error >= 0 else -error)
    if moved > RESPONSE_SUM_MAX or lag > RESPONSE_SUM_MAX:
        return moved >> 1, lag >> 1
    return moved, lag


def servo_engaged(moved_raw: int, lag_raw: int, cal: Calibration) -> bool:
    """Whether the servo may act: the actuator has moved ``servo_evidence_raw`` through
    events, and less than ``servo_gate_q8`` of its error per period (a slow actuator; on a
    fast one behind a delay the servo rings)."""
    return (cal.actuator_kf_q8 > 0 and moved_raw >= cal.servo_evidence_raw
            and moved_raw * 256 < lag_raw * cal.servo_gate_q8)


def closing_too_fast(slip_prev_raw: int, slip_raw: int, reengage_steps: int | None,
                     cal: Calibration) -> bool:
    """Whether the slip's magnitude fell by more than the limit since last period (slip LSB
    per period; a limit of 0: never). The I-correction then holds: the clutch torque above
    the locked one that closes the slip at a rate r is If*r, so a correction chasing an
    acceleration the car cannot reach (a heavier car than the model) would spend the slip at
    once and hump the car. The limit is ``close_rate_control_raw`` in control, and in
    REENGAGE (``reengage_steps`` into it) ``close_rate_reengage_raw`` rising by
    ``close_rate_rise_q8`` per period, so a large slip still closes in bounded time."""
    if reengage_steps is None:
        limit = cal.close_rate_control_raw
    elif cal.close_rate_reengage_raw <= 0:
        limit = 0
    else:
        limit = cal.close_rate_reengage_raw + mul_shift_round(
            clamp(reengage_steps, 0, 1 << 20), cal.close_rate_rise_q8, 8)
    before = slip_prev_raw if slip_prev_raw >= 0 else -slip_prev_raw
    now = slip_raw if slip_raw >= 0 else -slip_raw
    return limit > 0 and before - now > limit


def lock_confirmed(lock_count: int, slip_raw: int, cal: Calibration, late: bool = False
                   ) -> bool:
    """Whether a closing slip counts as locked, so the clamp may ramp to the idle one: inside
    the lock band for ``lock_confirm_steps``, and (with ``lock_settle_steps``) within
    ``lock_exact_raw`` of 0, that long inside the band (a speed sensor's offset), or
    ``late`` (a planned closing past its plan, where finishing counts more than the jolt: a
    slip that stalls at the band's edge would never settle). The ramp adds 0.5 N m of
    capacity per millisecond: with 0.3 rad/s of slip left it closes the rest at once, and
    the flywheel's If x 0.3 rad/s reaches the wheels as a jolt (T50 in 3rd gear: 2.7 % of
    the step, the case's hump)."""
    if lock_count < cal.lock_confirm_steps:
        return False
    if cal.lock_settle_steps <= 0 or late:
        return True
    magnitude = slip_raw if slip_raw >= 0 else -slip_raw
    return magnitude <= cal.lock_exact_raw or lock_count >= cal.lock_settle_steps


def slip_closing(slip_raw: int, reengage_steps: int, gear: GearCal | None,
                 cal: Calibration) -> int:
    """What the feed-forward law's re-engagement integrates: :func:`slip_error` times the
    gear's ``slip_scale_q8``, so the closing torque does not scale with the gear's gain."""
    return slip_scaled(slip_error(slip_raw, reengage_steps, cal, gear), gear)


def slip_scaled(value: int, gear: GearCal | None) -> int:
    """A slip term times the gear's ``slip_scale_q8`` (1.0 without a valid gear)."""
    return mul_shift_round(value, gear.slip_scale_q8 if gear is not None else 256, 8)


def feedforward_start_q8(event_mode: int, cal: Calibration, gear: GearCal) -> int:
    """The share (Q8) of the carried torque the feed-forward law's clutch drops to at an
    event: ``ff_start_q8``, or at a tip-out ``ff_start_tip_out_q8`` times the gear's
    :attr:`GearCal.tip_out_start_q8`."""
    if event_mode != TIP_OUT:
        return cal.ff_start_q8
    return mul_shift_round(cal.ff_start_tip_out_q8, gear.tip_out_start_q8, 8)


def feedforward_along(start_unm: int, target_unm: int, event_mode: int, event_steps: int,
                      cal: Calibration, gear: GearCal | None) -> int:
    """The feed-forward torque (uNm) ``event_steps`` into the event, from where the event
    started it towards ``target_unm``: a tip-in's rises by at most ``ff_rise_unm`` per period
    (as fast as the engine's torque, so the slip stops growing once the clutch carries the
    target); a tip-out's (and any without a rise) moves by the ramp's share of the span."""
    if cal.ff_rise_unm > 0 and event_mode != TIP_OUT:
        return min(target_unm, start_unm + cal.ff_rise_unm * event_steps)
    frac = clamp(event_steps * feedforward_ramp_q16(event_mode, cal, gear), 0, 65536)
    return start_unm + mul_shift_round(target_unm - start_unm, frac, 16)


def feedforward_ramp_q16(event_mode: int, cal: Calibration, gear: GearCal | None) -> int:
    """The feed-forward ramp's rate (of its span per period, Q16): ``ff_ramp_q16``, or at a
    tip-out ``ff_ramp_tip_out_q16`` times the gear's :attr:`GearCal.tip_out_ramp_q8`."""
    if event_mode != TIP_OUT:
        return cal.ff_ramp_q16
    factor = gear.tip_out_ramp_q8 if gear is not None else 256
    rate = mul_shift_round(cal.ff_ramp_tip_out_q16, factor, 8)
    return rate if rate > 1 else 1


def tip_out_feedforward(tf_cnm: int, u: int, gear: GearCal, cal: Calibration) -> int:
    """Capacity (uNm) a margin below the locked clutch torque Tf - If*n*u."""
    return clamp(mul_shift_round(locked_torque(tf_cnm, u, gear), cal.tip_out_margin_q8, 8),
                 0, TC_MAX_UNM)
