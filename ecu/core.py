"""The ECU core: one pure ``step(state, inputs, cal) -> (state, outputs)`` per task period.

Integers only (no floats, no ``/``: a test inspects this package's source), inputs and outputs
in the DBC's raw units, time counted in steps. The same step runs from a unit test, the
in-process simulation or the CAN node, with identical results.

Sequence of one event (modes are the DBC's ``EcuMode``):

IDLE (full clamp) -> TIP_IN / TIP_IN_BACKLASH / TIP_OUT on a debounced pedal rate: the I-law
runs for ``control_steps`` (fewer after a large tip-in) -> REENGAGE: the I-law goes on, at
the gain it ended with, towards a slightly higher acceleration that closes the slip
(escalating without a cap after ``reengage_escalate_steps``); once the slip stays under
``lock_slip_raw`` for ``lock_confirm_steps`` the clamp ramps back to full -> IDLE. After
``reengage_timeout_steps`` the clamp ramps to full whatever the slip: the bound on relock.
Through events the clutch's friction is learnt (:mod:`ecu.friction`) and scales every clamp.

Faults: if the pedal, engine, wheel-speed or transmission inputs are invalid (the receiver's
E2E, timeout and range checks) the ECU drops any intervention, ramps the clamp back to full
and reports FAULT; it returns to IDLE after ``recover_steps`` good cycles at full clamp. An
invalid gradient only sets its flag (the estimate assumes a level road). Limits: one event
at a time (a pedal event during an intervention is ignored until IDLE); gears without
calibration (neutral, 4th+) never intervene.
"""

from __future__ import annotations

from typing import NamedTuple

from ecu import planned_closing as plan
from ecu.calibration import LAW_FEEDFORWARD, Calibration, GearCal
from ecu.controller import (
    TC_MAX_UNM,
    actuator_response,
    clamp_command,
    closing_too_fast,
    control_steps_for,
    corrected_torque,
    feedforward_along,
    feedforward_ramp_q16,
    feedforward_start_q8,
    feedforward_torque,
    gain,
    idle_clamp,
    integrate,
    integrator_for,
    lock_confirmed,
    locked_torque,
    reengage_accel_offset,
    servo_command,
    servo_engaged,
    slip_closing,
    slip_push,
    slip_scaled,
    slip_torque,
    tip_out_feedforward,
    torque_from_integrator,
)
from ecu.fixed import clamp, mul_shift_round
from ecu.friction import applied_scale, carried_torque, friction_scale, hedged, scaled_clamp
from ecu.modes import (
    FAULT,
    IDLE,
    INIT,
    REENGAGE,
    TIP_IN,
    TIP_IN_BACKLASH,
    TIP_OUT,
    classify_event,
    torque_follows,
    update_debounce,
)
from ecu.ports import EcuInputs, EcuOutputs
from ecu.signals import ACCEL_LIMIT, desired_accel, load_torque_cnm, measured_accel
from ecu.state import EcuState, initial_state

__all__ = ["EcuInputs", "EcuOutputs", "EcuState", "initial_state", "step"]

_CONTROL_MODES = (TIP_IN, TIP_IN_BACKLASH, TIP_OUT)
#: the clamp-force servo acts through an event only (at idle the clamp moves slowly)
_SERVO_MODES = (TIP_IN, TIP_IN_BACKLASH, TIP_OUT, REENGAGE)
_TORQUE_OFFSET_RAW = 1000  # EngineTorqueActual: 0.1 Nm LSB, offset -100 Nm
_SLIP_LIMIT = 32767


def _push(hist: tuple[int, ...], value: int) -> tuple[int, ...]:
    return hist[1:] + (value,)


class _Signals(NamedTuple):
    """What one period's inputs say, before the mode machine looks at them."""

    inputs_ok: bool  # pedal, engine, wheels and transmission all valid
    gear: GearCal | None  # the engaged gear's calibration (None: none, or invalid)
    wheel_hist: tuple[int, ...]
    pedal_hist: tuple[int, ...]
    torque_hist: tuple[int, ...]
    y: int  # measured wheel acceleration, mrad/s^2
    y_pre: int  # the same before the pedal moved
    tf_cnm: int  # engine torque, cN m
    u: int  # desired acceleration, mrad/s^2
    slip: int  # engine minus transmission input speed, 0.25 rpm
    lock_count: int  # consecutive periods with the slip inside the lock band
    debounce: int  # the pedal-rate debounce counter (signed: the rate's direction)
    filled: int  # valid history samples collected since start
    good: int  # consecutive good input cycles


def _signals(st: EcuState, x: EcuInputs, cal: Calibration) -> _Signals:
    inputs_ok = x.pedal_ok and x.engine_ok and x.wheels_ok and x.trans_ok
    gear = cal.gear(x.gear_raw) if x.trans_ok else None
    wheel_sum = clamp(x.wheel_fl_raw, 0, 65535) + clamp(x.wheel_fr_raw, 0, 65535)
    wheel_hist = _push(st.wheel_hist, wheel_sum if x.wheels_ok else st.wheel_hist[-1])
    pedal_hist = _push(st.pedal_hist, clamp(x.pedal_raw, 0, 255) if x.pedal_ok
                       else st.pedal_hist[-1])
    win = cal.accel_window_steps
    tf_cnm = (clamp(x.engine_torque_raw, 0, 4095) - _TORQUE_OFFSET_RAW) * 10
    torque_hist = _push(st.torque_hist, tf_cnm if x.engine_ok else st.torque_hist[-1])
    grade = clamp(x.grade_raw, -32767, 32767) if x.grade_ok else 0
    tt_cnm = load_torque_cnm(wheel_hist[-1], grade, cal)
    slip = clamp(clamp(x.engine_speed_raw, 0, 65535) - clamp(x.trans_speed_raw, 0, 65535),
                 -_SLIP_LIMIT, _SLIP_LIMIT)
    locked = -cal.lock_slip_raw <= slip <= cal.lock_slip_raw
    return _Signals(
        inputs_ok=inputs_ok, gear=gear, wheel_hist=wheel_hist, pedal_hist=pedal_hist,
        torque_hist=torque_hist,
        y=measured_accel(wheel_hist[-1], wheel_hist[-1 - win], cal),
        y_pre=measured_accel(wheel_hist[win], wheel_hist[0], cal),  # before the pedal moved
        tf_cnm=tf_cnm, u=desired_accel(tf_cnm, tt_cnm, gear) if gear is not None else 0,
        slip=slip, lock_count=clamp(st.lock_count + 1, 0, 255) if locked else 0,
        debounce=update_debounce(st.debounce, pedal_hist[-1] - pedal_hist[0], cal),
        filled=clamp(st.filled + (1 if inputs_ok else 0), 0, 1 << 16),
        good=clamp(st.good_count + 1, 0, 1 << 16) if inputs_ok else 0)


def step(st: EcuState, x: EcuInputs, cal: Calibration) -> tuple[EcuState, EcuOutputs]:
    """One task period: read the inputs, run the mode machine, build the outputs."""
    s = _signals(st, x, cal)
    st = _learn_friction(st, s, x, cal)
    w = st._replace(steps=st.steps + 1, event_steps=clamp(st.event_steps + 1, 0, 1 << 20),
                    wheel_hist=s.wheel_hist, pedal_hist=s.pedal_hist, torque_hist=s.torque_hist,
                    lock_count=s.lock_count,
                    filled=s.filled, good_count=s.good)
    if not s.inputs_ok and w.mode != INIT:
        w = _enter_fault(w, cal)
    elif w.mode in _CONTROL_MODES:
        w = _control(w, s, cal)
    else:
        w = _MODE_STEPS[w.mode](w, s, cal)
    if w.mode in (IDLE, INIT):
        w = w._replace(gain=0, tc_unm=0)
    new = w._replace(steps=clamp(w.steps, 0, 1 << 20), debounce=clamp(s.debounce, -255, 255),
                     tf_prev_cnm=s.tf_cnm, slip_prev_raw=s.slip,
                     speed_prev_raw=clamp(x.engine_speed_raw, 0, 65535) if x.engine_ok else -1)
    if _measured(x) and new.mode in _SERVO_MODES:  # learn the actuator's lag in events
        moved, lag = actuator_response(new.clamp_seen_raw, new.clamp_sent_raw,
                                       x.clamp_actual_raw, new.clamp_moved_raw, new.clamp_lag_raw)
        new = new._replace(clamp_seen_raw=clamp(x.clamp_actual_raw, 0, 65535),
                           clamp_moved_raw=moved, clamp_lag_raw=lag)
    else:
        new = new._replace(clamp_seen_raw=-1)
    out = _outputs(new, s, x, cal)
    return new._replace(clamp_sent_raw=out.clamp_force_req_raw), out


def _learn_friction(st: EcuState, s: _Signals, x: EcuInputs, cal: Calibration) -> EcuState:
    """Last period's evidence on the friction (:mod:`ecu.friction`), in events only; the
    first slip of an event hands the hedged factor to the learner."""
    if st.mode in _SERVO_MODES and not st.event_slipped \
            and (s.slip if s.slip >= 0 else -s.slip) >= cal.friction_slip_min_raw:
        st = st._replace(event_slipped=True,
                         friction_scale_q12=hedged(st.friction_scale_q12, False, cal))
    if st.mode not in _SERVO_MODES or st.clamp_seen_raw < 0 or st.speed_prev_raw < 0 \
            or not (x.engine_ok and _measured(x)):
        return st
    carried = carried_torque(st.tf_prev_cnm + s.tf_cnm, x.engine_speed_raw, st.speed_prev_raw,
                             cal)
    mean_clamp = mul_shift_round(st.clamp_seen_raw + clamp(x.clamp_actual_raw, 0, 65535), 1, 1)
    return st._replace(friction_scale_q12=friction_scale(
        st.friction_scale_q12, carried, mean_clamp, st.slip_prev_raw, s.slip, cal))


def _measured(x: EcuInputs) -> bool:
    """TCU_1 is valid and says the actuator follows."""
    return x.actuator_ok and x.actuator_status_raw == 0


def _clamp_for(tc_unm: int, w: EcuState, cal: Calibration) -> int:
    """The clamp request for a torque capacity, at the friction learnt (hedged until the
    clutch slips in the event)."""
    return scaled_clamp(clamp_command(tc_unm, cal),
                        hedged(w.friction_scale_q12, w.event_slipped, cal), cal)


def _idle_clamp_for(w: EcuState, s: _Signals, cal: Calibration) -> int:
    """The idle clamp, at the friction learnt."""
    return scaled_clamp(idle_clamp(s.tf_cnm, s.y, s.gear, cal), w.friction_scale_q12, cal)


def _ramp_up(clamp_raw: int, cal: Calibration) -> int:
    """The clamp one ramp step closer to full."""
    return clamp(clamp_raw + cal.clamp_ramp_raw, 0, cal.clamp_max_raw)


def _enter_fault(w: EcuState, cal: Calibration) -> EcuState:
    """Invalid inputs: drop any intervention, ramp the clamp back to full."""
    mode, steps = (w.mode, w.steps) if w.mode == FAULT else (FAULT, 0)
    return w._replace(mode=mode, steps=steps, gain=0, integ=0, tc_unm=0, reengage_du=0,
                      ramping=False, feedforward=False, clamp_raw=_ramp_up(w.clamp_raw, cal))


def _init(w: EcuState, s: _Signals, cal: Calibration) -> EcuState:
    """Power-up: full clamp until the histories hold valid inputs."""
    w = w._replace(clamp_raw=cal.clamp_max_raw)
    if s.inputs_ok and s.filled >= len(s.wheel_hist):
        w = w._replace(mode=IDLE, steps=0)
    return w


def _fault(w: EcuState, s: _Signals, cal: Calibration) -> EcuState:
    """Inputs good again: back to IDLE after ``recover_steps`` of them at full clamp."""
    w = w._replace(clamp_raw=_ramp_up(w.clamp_raw, cal))
    if s.good >= cal.recover_steps and w.clamp_raw == cal.clamp_max_raw:
        w = w._replace(mode=IDLE, steps=0)
    return w


def _idle(w: EcuState, s: _Signals, cal: Calibration) -> EcuState:
    """The idle clamp; a debounced pedal event starts an intervention, bumplessly."""
    w = w._replace(clamp_raw=_idle_clamp_for(w, s, cal))
    gear = s.gear
    event = classify_event(s.debounce, s.y_pre, cal)
    if event == IDLE or gear is None:
        return w
    if not torque_follows(event, s.torque_hist, cal):
        if abs(s.debounce) == cal.debounce_steps:  # counted once per pedal event
            return w._replace(implausible=clamp(w.implausible + 1, 0, 255))
        return w
    k = gain(event, 0, cal, gear.gain_scale_q8)
    w = w._replace(event_slipped=False)  # a new event: the friction hedged until it slips
    if cal.law == LAW_FEEDFORWARD:  # from below the carried torque; the correction from 0
        start = feedforward_start_q8(event, cal, gear)
        tc = clamp(mul_shift_round(locked_torque(s.tf_cnm, s.y, gear), start, 8), 0, TC_MAX_UNM)
        return w._replace(mode=event, steps=0, event_mode=event, event_steps=0, gain=k,
                          feedforward=False, integ=0, tc_unm=tc, ff_start_unm=tc,
                          event_tf_cnm=s.torque_hist[0], clamp_raw=_clamp_for(tc, w, cal))
    if event == TIP_OUT:
        tc = tip_out_feedforward(s.tf_cnm, s.u, gear, cal)
    else:  # bumpless: the torque the locked clutch carries now, Tf - If*n*y
        tc = clamp(locked_torque(s.tf_cnm, s.y, gear), 0, TC_MAX_UNM)
    integ = integrator_for(tc, k, cal)
    tc = torque_from_integrator(integ, k, cal)
    return w._replace(mode=event, steps=0, event_mode=event, event_steps=0, gain=k,
                      feedforward=event == TIP_OUT, integ=integ, tc_unm=tc,  # ramping/du set later
                      event_tf_cnm=s.torque_hist[0], clamp_raw=_clamp_for(tc, w, cal))


def _control(w: EcuState, s: _Signals, cal: Calibration) -> EcuState:
    """TIP_IN, TIP_IN_BACKLASH, TIP_OUT: the I-law for ``control_steps``, then REENGAGE."""
    k = gain(w.mode, w.steps, cal, _scale(s.gear))
    feedforward = w.feedforward
    if cal.law == LAW_FEEDFORWARD:  # the correction waits for the ramp and the window
        settled = (w.event_steps - cal.accel_window_steps) \
            * feedforward_ramp_q16(w.event_mode, cal, s.gear) >= 65536
        integ = integrate(w.integ, s.u - s.y if settled else 0, k,
                          w.clamp_raw >= cal.clamp_max_raw
                          or closing_too_fast(w.slip_prev_raw, s.slip, None, cal),
                          w.tc_unm <= 0, cal)
        ff = _feedforward(w, s, 0, cal)
        # the lower share ahead of the target (either tip-in), not with a slow actuator (it
        # closes late)
        ahead = w.event_mode != TIP_OUT and s.y > s.u \
            and not servo_engaged(w.clamp_moved_raw, w.clamp_lag_raw, cal)
        push = slip_push(slip_torque(s.slip, None, cal, s.gear), ff, cal, ahead)
        tc = corrected_torque(ff + push, integ, k, cal)
    elif feedforward and (s.tf_cnm - w.tf_prev_cnm < -cal.torque_settled_cnm
                        or w.steps <= cal.debounce_steps):
        # tip-out, engine torque still falling: capacity just below the locked torque, so
        # the clutch slips forward and the wheels see a smooth positive torque
        tc = tip_out_feedforward(s.tf_cnm, s.u, s.gear, cal) if s.gear is not None else 0
        integ = integrator_for(tc, k, cal)
    else:
        feedforward = False
        integ = integrate(w.integ, s.u - s.y, k, w.clamp_raw >= cal.clamp_max_raw,
                          w.tc_unm <= 0, cal)
    if cal.law != LAW_FEEDFORWARD:
        tc = torque_from_integrator(integ, k, cal)
    w = w._replace(gain=k, integ=integ, tc_unm=tc, clamp_raw=_clamp_for(tc, w, cal),
                   feedforward=feedforward)
    if w.steps >= control_steps_for(w.event_mode, s.tf_cnm - w.event_tf_cnm, cal, s.gear):
        w = w._replace(mode=REENGAGE, steps=0, reengage_du=0, close_p_unm=0,
                       close_from_raw=clamp(s.slip if s.slip >= 0 else -s.slip, 0, 32767),
                       ramping=lock_confirmed(s.lock_count, s.slip, cal))
    return w


def _reengage(w: EcuState, s: _Signals, cal: Calibration) -> EcuState:
    """Close the slip at the event's gain, then ramp the clamp to the idle clamp; IDLE."""
    full = cal.clamp_max_raw
    k = gain(w.event_mode, w.event_steps, cal, _scale(s.gear))
    # overdue for good: ramp to full clamp, and IDLE only once the clutch is locked there
    overdue = w.steps >= cal.reengage_timeout_steps
    if overdue:
        w = w._replace(ramping=True)
    if w.ramping:
        target = full if overdue else _idle_clamp_for(w, s, cal)
        clamp_raw = min(_ramp_up(w.clamp_raw, cal), max(target, w.clamp_raw))
        if clamp_raw >= target and (not overdue or s.lock_count >= cal.lock_confirm_steps):
            # (gain and torque: step() reports 0 in IDLE)
            return w._replace(mode=IDLE, steps=0, integ=0, reengage_du=0, ramping=False,
                              clamp_raw=clamp_raw)
        return w._replace(gain=k, clamp_raw=clamp_raw)
    du = reengage_accel_offset(w.reengage_du, s.slip,
                               w.steps >= cal.reengage_escalate_steps, cal)
    if cal.law == LAW_FEEDFORWARD and cal.close_plan_steps > 0 and w.event_mode != TIP_OUT:
        return _planned(w, s, du, k, cal)
    # the feed-forward law's correction integrates the slip now: the slip surely closes
    error = (slip_closing(s.slip, w.steps, s.gear, cal) if cal.law == LAW_FEEDFORWARD
             else s.u + du - s.y)
    integ = integrate(w.integ, error, k, w.clamp_raw >= full
                      or closing_too_fast(w.slip_prev_raw, s.slip, w.steps, cal),
                      w.tc_unm <= 0, cal)
    if cal.law == LAW_FEEDFORWARD:
        tc = corrected_torque(_feedforward(w, s, du, cal)
                              + slip_torque(s.slip, w.steps, cal, s.gear), integ, k, cal)
    else:
        tc = torque_from_integrator(integ, k, cal)
    return _closing(w, s, k, du, integ, tc, cal)


def _planned(w: EcuState, s: _Signals, du: int, k: int, cal: Calibration) -> EcuState:
    """A tip-in's planned closing (:mod:`ecu.planned_closing`): the feed-forward torque, J
    times the planned rate (a longer plan behind a slow actuator or on a clutch found weak),
    and a P- and an I-term on how far the slip is behind the plan; then the ramp to idle."""
    length = plan.plan_steps_for(w.event_steps - w.steps, w.clamp_moved_raw, w.clamp_lag_raw,
                                 applied_scale(w.friction_scale_q12, cal), w.close_from_raw,
                                 (s.tf_cnm - w.event_tf_cnm) * 10_000, s.gear, cal)
    planned, rate_q8 = plan.closing_plan(w.steps, w.close_from_raw, length, cal, s.gear)
    behind = clamp((s.slip if s.slip >= 0 else -s.slip) - planned, -32767, 32767)
    integ = integrate(w.integ, slip_scaled(behind, s.gear), k,
                      w.clamp_raw >= cal.clamp_max_raw, w.tc_unm <= 0, cal)
    p_unm = plan.behind_torque_unm(w.close_p_unm, behind, w.clamp_moved_raw, w.clamp_lag_raw, cal)
    push = clamp(p_unm + plan.planned_excess_unm(rate_q8, s.gear, cal), -TC_MAX_UNM, TC_MAX_UNM)
    # the gear's share of the offset while the plan runs, rising to all of it past the plan
    share = mul_shift_round(du, plan.offset_share_q8(s.gear, planned, w.steps - length, cal), 8)
    tc = corrected_torque(_feedforward(w, s, share, cal) + push, integ, k, cal)
    return _closing(w._replace(close_p_unm=p_unm), s, k, du, integ, tc, cal, late=planned == 0)


def _closing(w: EcuState, s: _Signals, k: int, du: int, integ: int, tc: int,
             cal: Calibration, late: bool = False) -> EcuState:
    """The state after a period that closes the slip: the ramp to idle starts once the
    clutch is locked (``late``: past the plan) or the clamp is full."""
    clamp_raw = _clamp_for(tc, w, cal)
    return w._replace(gain=k, reengage_du=du, integ=integ, tc_unm=tc, clamp_raw=clamp_raw,
                      ramping=lock_confirmed(s.lock_count, s.slip, cal, late)
                      or clamp_raw >= cal.clamp_max_raw)


def _feedforward(w: EcuState, s: _Signals, du: int, cal: Calibration) -> int:
    """The feed-forward law's torque this period: from where the event started it to the
    desired acceleration's, along a tip-in's rise or the ramp (none without a gear)."""
    if s.gear is None:
        return 0
    target = feedforward_torque(s.tf_cnm, s.u, du, s.gear)
    return feedforward_along(w.ff_start_unm, target, w.event_mode, w.event_steps, cal, s.gear)


def _scale(gear: GearCal | None) -> int:
    """The engaged gear's gain factor (1.0 without a valid gear)."""
    return gear.gain_scale_q8 if gear is not None else 256


_MODE_STEPS = {INIT: _init, FAULT: _fault, IDLE: _idle, REENGAGE: _reengage}


def _outputs(new: EcuState, s: _Signals, x: EcuInputs, cal: Calibration) -> EcuOutputs:
    """The frames' raw values from the new state."""
    servo = _measured(x) and new.mode in _SERVO_MODES \
        and servo_engaged(new.clamp_moved_raw, new.clamp_lag_raw, cal)  # a slow actuator
    return EcuOutputs(
        clamp_force_req_raw=servo_command(new.clamp_raw, x.clamp_actual_raw, cal) if servo
        else new.clamp_raw,
        # below full clamp for an event or a fault's ramp (not the idle clamp of a law that
        # holds the clutch just above what it carries)
        intervention=1 if new.clamp_raw < cal.clamp_max_raw and new.mode != IDLE else 0,
        mode=new.mode,
        fault_pedal=0 if x.pedal_ok else 1,
        fault_engine=0 if x.engine_ok else 1,
        fault_wheel_speed=0 if x.wheels_ok else 1,
        fault_transmission=0 if x.trans_ok else 1,
        fault_gradient=0 if x.grade_ok else 1,
        fault_actuator=0 if _measured(x) else 1,
        gain_raw=clamp(new.gain, 0, 65534),
        clutch_torque_cmd_raw=clamp(mul_shift_round(new.tc_unm, 6711, 26), 0, 65534),  # uNm/1e4
        accel_desired_raw=clamp(s.u, -ACCEL_LIMIT, ACCEL_LIMIT),
        accel_measured_raw=clamp(s.y, -ACCEL_LIMIT, ACCEL_LIMIT),
        slip_raw=s.slip,
        implausible_events=new.implausible,
    )
