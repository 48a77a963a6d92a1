"""The ECU core: one pure ``step(state, inputs, cal) -> (state, outputs)`` per task period.

Integers only (no floats, no ``/``: a test inspects this package's source), inputs and outputs
in the DBC's raw units, time counted in steps. The same step runs from a unit test, the
in-process simulation or the CAN node, with identical results.

Sequence of one event (modes are the DBC's ``EcuMode``):

IDLE (full clamp) -> TIP_IN / TIP_IN_BACKLASH / TIP_OUT on a debounced pedal rate: the I-law
runs for ``control_steps`` -> REENGAGE: the I-law goes on, at the gain it ended with, towards
a slightly higher acceleration that closes the slip (escalating without a cap after
``reengage_escalate_steps``, which bounds the time); once the slip stays under
``lock_slip_raw`` for ``lock_confirm_steps`` the clamp ramps back to full -> IDLE.

Faults: if the pedal, engine, wheel-speed or transmission inputs are invalid (the receiver's
E2E, timeout and range checks) the ECU drops any intervention, ramps the clamp back to full
and reports FAULT; it returns to IDLE after ``recover_steps`` good cycles at full clamp. An
invalid gradient only sets its flag (the estimate assumes a level road).

Limits: one event at a time (a pedal event during an intervention is ignored until IDLE);
gears without calibration (neutral, 4th+) never intervene.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from ecu.calibration import FORM_GAIN_AFTER, Calibration, GearCal
from ecu.controller import (
    TC_MAX_UNM,
    clamp_command,
    gain,
    integrate,
    reengage_accel_offset,
    torque_from_integrator,
)
from ecu.fixed import clamp, mul_shift_round, sat_s32
from ecu.modes import (
    FAULT,
    IDLE,
    INIT,
    REENGAGE,
    TIP_IN,
    TIP_IN_BACKLASH,
    TIP_OUT,
    classify_event,
    update_debounce,
)
from ecu.signals import ACCEL_LIMIT, desired_accel, load_torque_cnm, measured_accel

__all__ = ["EcuInputs", "EcuOutputs", "EcuState", "initial_state", "step"]

_CONTROL_MODES = (TIP_IN, TIP_IN_BACKLASH, TIP_OUT)
_TORQUE_OFFSET_RAW = 1000  # EngineTorqueActual: 0.1 Nm LSB, offset -100 Nm
_SLIP_LIMIT = 32767


@dataclass(frozen=True, slots=True)
class EcuInputs:
    """Raw DBC values and their validity (from the receiver's checks)."""

    pedal_raw: int  # AccelPedalPos, 0.4 %
    engine_speed_raw: int  # EngineSpeed, 0.25 rpm
    engine_torque_raw: int  # EngineTorqueActual, 0.1 Nm offset -100 Nm
    wheel_fl_raw: int  # WheelSpeedFL, 0.0025 rad/s
    wheel_fr_raw: int  # WheelSpeedFR
    trans_speed_raw: int  # TransInputSpeed, 0.25 rpm
    gear_raw: int  # GearEngaged
    grade_raw: int = 0  # RoadGradient, 1e-4 rad
    clamp_actual_raw: int = 0  # ClampForceActual, 0.1 N
    actuator_status_raw: int = 0  # ActuatorStatus
    pedal_ok: bool = True
    engine_ok: bool = True
    wheels_ok: bool = True
    trans_ok: bool = True
    grade_ok: bool = True
    actuator_ok: bool = True


class EcuOutputs(NamedTuple):
    """Raw values for CLUTCH_REQ, CLUTCH_STATUS and CLUTCH_DIAG."""

    clamp_force_req_raw: int
    intervention: int
    mode: int
    fault_pedal: int
    fault_engine: int
    fault_wheel_speed: int
    fault_transmission: int
    fault_gradient: int
    fault_actuator: int
    gain_raw: int  # 0.1 N m s/rad
    clutch_torque_cmd_raw: int  # 0.01 N m
    accel_desired_raw: int  # 0.001 rad/s^2
    accel_measured_raw: int
    slip_raw: int  # 0.25 rpm


class EcuState(NamedTuple):
    """Everything the ECU remembers between steps. State and outputs are named tuples (as
    immutable as a frozen dataclass, and built several times faster: the core runs once per
    period on every rig); the inputs stay a dataclass, for ``dataclasses.replace`` in tests."""

    mode: int
    steps: int  # since the event (control) or since entering the mode
    wheel_hist: tuple[int, ...]  # wheel-speed sums, newest last
    pedal_hist: tuple[int, ...]  # pedal raw, newest last
    debounce: int
    gain: int
    integ: int  # integrator (uNm, or 1e-5 rad/s for the "after" form)
    tc_unm: int  # torque capacity commanded
    reengage_du: int  # re-engagement: extra desired acceleration, mrad/s^2
    clamp_raw: int  # clamp-force request
    lock_count: int
    ramping: bool  # re-engagement: clutch locked, clamp ramping to full
    good_count: int  # consecutive good input cycles (fault recovery)
    filled: int  # history samples collected since start
    tf_prev_cnm: int = 0  # engine torque one step ago (tip-out feed-forward)
    event_mode: int = IDLE  # the event being handled (its gain program runs on in REENGAGE)
    event_steps: int = 0  # steps since that event
    feedforward: bool = False  # tip-out: capacity still follows the falling engine torque


def _history_lengths(cal: Calibration) -> tuple[int, int]:
    wheel = cal.accel_window_steps + cal.pedal_window_steps + cal.debounce_steps + 1
    return wheel, cal.pedal_window_steps + 1


def initial_state(cal: Calibration) -> EcuState:
    """Power-up: INIT at full clamp until the histories are filled with valid inputs."""
    nw, np_ = _history_lengths(cal)
    return EcuState(mode=INIT, steps=0, wheel_hist=(0,) * nw, pedal_hist=(0,) * np_,
                    debounce=0, gain=0, integ=0, tc_unm=0, reengage_du=0,
                    clamp_raw=cal.clamp_max_raw, lock_count=0, ramping=False, good_count=0,
                    filled=0)


def _push(hist: tuple[int, ...], value: int) -> tuple[int, ...]:
    return hist[1:] + (value,)


def step(st: EcuState, x: EcuInputs, cal: Calibration) -> tuple[EcuState, EcuOutputs]:
    """One task period."""
    inputs_ok = x.pedal_ok and x.engine_ok and x.wheels_ok and x.trans_ok
    gear = cal.gear(x.gear_raw) if x.trans_ok else None

    # -- signals ----------------------------------------------------------------------------
    wheel_sum = clamp(x.wheel_fl_raw, 0, 65535) + clamp(x.wheel_fr_raw, 0, 65535)
    wheel_hist = _push(st.wheel_hist, wheel_sum if x.wheels_ok else st.wheel_hist[-1])
    pedal_hist = _push(st.pedal_hist, clamp(x.pedal_raw, 0, 255) if x.pedal_ok
                       else st.pedal_hist[-1])
    win = cal.accel_window_steps
    y = measured_accel(wheel_hist[-1], wheel_hist[-1 - win], cal)
    y_pre = measured_accel(wheel_hist[win], wheel_hist[0], cal)  # before the pedal moved
    tf_cnm = (clamp(x.engine_torque_raw, 0, 4095) - _TORQUE_OFFSET_RAW) * 10
    grade = clamp(x.grade_raw, -32767, 32767) if x.grade_ok else 0
    tt_cnm = load_torque_cnm(wheel_hist[-1], grade, cal)
    u = desired_accel(tf_cnm, tt_cnm, gear) if gear is not None else 0
    slip = clamp(clamp(x.engine_speed_raw, 0, 65535) - clamp(x.trans_speed_raw, 0, 65535),
                 -_SLIP_LIMIT, _SLIP_LIMIT)
    lock_count = clamp(st.lock_count + 1, 0, 255) if -cal.lock_slip_raw <= slip <= \
        cal.lock_slip_raw else 0
    debounce = update_debounce(st.debounce, pedal_hist[-1] - pedal_hist[0], cal)
    filled = clamp(st.filled + (1 if inputs_ok else 0), 0, 1 << 16)

    mode, steps_, k, integ = st.mode, st.steps + 1, st.gain, st.integ
    event_mode, event_steps = st.event_mode, clamp(st.event_steps + 1, 0, 1 << 20)
    tc, du = st.tc_unm, st.reengage_du
    clamp_raw, ramping, feedforward = st.clamp_raw, st.ramping, st.feedforward
    good = clamp(st.good_count + 1, 0, 1 << 16) if inputs_ok else 0
    full = cal.clamp_max_raw

    # -- mode machine -----------------------------------------------------------------------
    if not inputs_ok and mode != INIT:
        if mode != FAULT:
            mode, steps_ = FAULT, 0
        k, integ, tc, du, ramping, feedforward = 0, 0, 0, 0, False, False
        clamp_raw = clamp(clamp_raw + cal.clamp_ramp_raw, 0, full)
    elif mode == INIT:
        clamp_raw = full
        if inputs_ok and filled >= len(wheel_hist):
            mode, steps_ = IDLE, 0
    elif mode == FAULT:
        clamp_raw = clamp(clamp_raw + cal.clamp_ramp_raw, 0, full)
        if good >= cal.recover_steps and clamp_raw == full:
            mode, steps_ = IDLE, 0
    elif mode == IDLE:
        clamp_raw = full
        event = classify_event(debounce, y_pre, cal) if gear is not None else IDLE
        if event != IDLE and gear is not None:
            mode, steps_, event_mode, event_steps = event, 0, event, 0
            k = gain(event, 0, cal)
            feedforward = event == TIP_OUT
            if event == TIP_OUT:
                tc = _tip_out_feedforward(tf_cnm, u, gear, cal)
            else:  # bumpless: the torque the locked clutch carries now, Tf - If*n*y
                tc = clamp(sat_s32(tf_cnm * 10_000 - mul_shift_round(y, gear.ifn_q8, 8)),
                           0, TC_MAX_UNM)
            integ = _integrator_for(tc, k, cal)
            tc = torque_from_integrator(integ, k, cal)
            clamp_raw = clamp_command(tc, cal)
            ramping, du = False, 0
    elif mode in _CONTROL_MODES:
        k = gain(mode, steps_, cal)
        if feedforward and (tf_cnm - st.tf_prev_cnm < -cal.torque_settled_cnm
                            or steps_ <= cal.debounce_steps):
            # tip-out, engine torque still falling: capacity just below the locked torque, so
            # the clutch slips forward and the wheels see a smooth positive torque
            tc = _tip_out_feedforward(tf_cnm, u, gear, cal) if gear is not None else 0
            integ = _integrator_for(tc, k, cal)
        else:
            feedforward = False
            integ = integrate(integ, u - y, k, clamp_raw >= full, tc <= 0, cal)
        tc = torque_from_integrator(integ, k, cal)
        clamp_raw = clamp_command(tc, cal)
        if steps_ >= cal.control_steps:
            mode, steps_, du = REENGAGE, 0, 0
            ramping = lock_count >= cal.lock_confirm_steps
    elif mode == REENGAGE:
        k = gain(st.event_mode, event_steps, cal)
        if not ramping:
            du = reengage_accel_offset(du, slip, steps_ >= cal.reengage_escalate_steps, cal)
            integ = integrate(integ, u + du - y, k, clamp_raw >= full, tc <= 0, cal)
            tc = torque_from_integrator(integ, k, cal)
            clamp_raw = clamp_command(tc, cal)
            if lock_count >= cal.lock_confirm_steps or clamp_raw >= full:
                ramping = True
        else:
            clamp_raw = clamp(clamp_raw + cal.clamp_ramp_raw, 0, full)
            if clamp_raw == full:
                mode, steps_, k, integ, tc, du, ramping = IDLE, 0, 0, 0, 0, 0, False

    if mode in (IDLE, INIT):
        k, tc = 0, 0
    new = EcuState(mode=mode, steps=clamp(steps_, 0, 1 << 20), wheel_hist=wheel_hist,
                   pedal_hist=pedal_hist, debounce=clamp(debounce, -255, 255), gain=k,
                   integ=integ, tc_unm=tc, reengage_du=du,
                   clamp_raw=clamp_raw, lock_count=lock_count, ramping=ramping,
                   good_count=good, filled=filled, tf_prev_cnm=tf_cnm,
                   feedforward=feedforward, event_mode=event_mode, event_steps=event_steps)
    out = EcuOutputs(
        clamp_force_req_raw=clamp_raw,
        intervention=1 if clamp_raw < full else 0,
        mode=mode,
        fault_pedal=0 if x.pedal_ok else 1,
        fault_engine=0 if x.engine_ok else 1,
        fault_wheel_speed=0 if x.wheels_ok else 1,
        fault_transmission=0 if x.trans_ok else 1,
        fault_gradient=0 if x.grade_ok else 1,
        fault_actuator=0 if x.actuator_ok and x.actuator_status_raw == 0 else 1,
        gain_raw=clamp(k, 0, 65534),
        clutch_torque_cmd_raw=clamp(mul_shift_round(tc, 6711, 26), 0, 65534),  # uNm/10^4
        accel_desired_raw=clamp(u, -ACCEL_LIMIT, ACCEL_LIMIT),
        accel_measured_raw=clamp(y, -ACCEL_LIMIT, ACCEL_LIMIT),
        slip_raw=slip,
    )
    return new, out


def _tip_out_feedforward(tf_cnm: int, u: int, gear: GearCal, cal: Calibration) -> int:
    """Capacity (uNm) a margin below the locked clutch torque Tf - If*n*u."""
    locked = sat_s32(tf_cnm * 10_000 - mul_shift_round(u, gear.ifn_q8, 8))
    return clamp(mul_shift_round(locked, cal.tip_out_margin_q8, 8), 0, TC_MAX_UNM)


def _integrator_for(tc_unm: int, k: int, cal: Calibration) -> int:
    """Integrator state that makes the current gain produce ``tc_unm`` (bumpless start).

    For the *after* form that is tc/k: found by bisection over the integrator's range so the
    step needs no divide (at most 21 multiply-compare rounds, once per event)."""
    if cal.gain_form != FORM_GAIN_AFTER:
        return tc_unm
    if k <= 0:
        return 0
    lo, hi = 0, 1 << 20
    while lo < hi:
        mid = (lo + hi + 1) >> 1
        if mid * k <= tc_unm:
            lo = mid
        else:
            hi = mid - 1
    return lo
