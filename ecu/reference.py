"""A floating-point reference of the control law, for back-to-back tests of the integer core.

Plain physics units (rad/s^2, N m, N, s), the state machine of :mod:`ecu.core`, the same raw
inputs and :class:`Calibration` (its integers as physical values: one design); no node uses it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

from ecu.calibration import FORM_GAIN_AFTER, LAW_FEEDFORWARD, SCHEDULE_PAPER, Calibration
from ecu.controller import RESPONSE_SUM_MAX
from ecu.core import EcuInputs
from ecu.modes import FAULT, IDLE, INIT, REENGAGE, TIP_IN, TIP_IN_BACKLASH, TIP_OUT
from ecu.reference_friction import applied_friction, hedged_friction, learnt_friction
from ecu.reference_phase import (
    closing_too_fast,
    control_periods,
    feedforward_along,
    feedforward_ramp,
    feedforward_start,
    gear_factors,
    idle_torque_nm,
    lock_confirmed,
    offset_share,
    planned_push,
    slip_push_nm,
)
from ecu.signals import ACCEL_LIMIT
from ecu.units import ACCEL_LSB, CLAMP_LSB_N, GAIN_LSB, SLIP_LSB_RAD_S, UNM

__all__ = ["ReferenceEcu", "ReferenceOutputs"]
_EVENT_MODES = (TIP_IN, TIP_IN_BACKLASH, TIP_OUT, REENGAGE)  # the friction is learnt in them
_WHEEL_LSB = 0.0025


class ReferenceOutputs(NamedTuple):
    """One period of the float twin, in physical units (compare with ``EcuOutputs``)."""

    mode: int
    clamp_n: float
    gain: float  # N m s/rad (0 outside an event, as the core reports it)
    torque_nm: float  # clutch torque capacity commanded
    accel_desired: float  # rad/s^2
    accel_measured: float  # rad/s^2
    slip_raw: int  # engine minus transmission input speed, 0.25 rpm


@dataclass
class ReferenceEcu:
    """Float twin of the core; ``step`` returns what the core's outputs report, in SI units."""

    cal: Calibration
    mode: int = INIT
    steps: int = 0
    event_mode: int = IDLE
    event_steps: int = 0
    wheel: list[float] = field(default_factory=list)  # wheel speed sums, rad/s
    pedal: list[float] = field(default_factory=list)  # %
    debounce: int = 0
    integ: float = 0.0
    tc_nm: float = 0.0
    du: float = 0.0
    clamp_n: float = 0.0
    lock_count: int = 0
    ramping: bool = False
    good: int = 0
    filled: int = 0
    tf_prev: float = 0.0
    feedforward: bool = False
    torque: list[float] = field(default_factory=list)  # N m over the event window
    gain: float = 0.0  # N m s/rad applied this period
    gear_scale: float = 1.0  # the engaged gear's gain factor
    slip_scale: float = 1.0  # ... and its slip-closing factor
    du_share: float = 1.0  # ... and the re-engagement offset's share in a planned closing
    j_share: float = 1.0  # ... and the slip's inertia over If
    up_share: float = 1.0  # ... and the planned rate's rise
    ff_start: float = 0.0  # feed-forward law: N m its ramp starts from
    gear_raw: int = 0
    slip_raw: int = 0  # this period's
    slip_prev_raw: int = 0  # last period's
    seen_n: float | None = None  # the measured clamp force last period of an event
    sent_n: float = 0.0  # the request sent last period
    moved_n: float = 0.0  # how far the measured force moved through events ...
    lag_n: float = 0.0  # ... and how far it was from the request then
    speed_prev: float | None = None  # engine speed last period, rad/s
    friction: float = 1.0  # mu_c / the friction learnt
    slipped: bool = False  # the clutch slipped in this event (ecu.friction.hedged)
    event_tf: float = 0.0  # N m, the engine torque before the event
    close_from: int = 0  # slip LSB, its magnitude entering REENGAGE (the planned closing's start)
    close_p: float = 0.0  # N m, the planned closing's P-term last period

    def __post_init__(self) -> None:
        c = self.cal
        nw = c.accel_window_steps + c.pedal_window_steps + c.debounce_steps + 1
        self.wheel, self.pedal = [0.0] * nw, [0.0] * (c.pedal_window_steps + 1)
        self.torque = [0.0] * (c.pedal_window_steps + c.debounce_steps + 1)
        self.clamp_n, self.dt = c.clamp_max_raw * CLAMP_LSB_N, c.task_period_us * 1e-6

    # -- physical constants recovered from the calibration --------------------------------
    def _gains(self, gear: int) -> tuple[float, float, float] | None:
        g = self.cal.gear(gear)
        if g is None:
            return None
        per_cnm = ACCEL_LSB / 0.01 / 65536.0  # (rad/s^2 per N m) per Q16 LSB
        return g.gf_q16 * per_cnm, g.gt_q16 * per_cnm, g.ifn_q8 / 256.0 * UNM / ACCEL_LSB

    def _jwn(self, gear: int) -> float:
        """Ic/n of ``gear``, N m per rad/s^2."""
        g = self.cal.gear(gear)
        return 0.0 if g is None else g.jwn_q8 / 256.0 * UNM / ACCEL_LSB

    def _idle_clamp(self, g: tuple[float, float, float] | None, tf: float, y: float,
                    full: float) -> float:
        c = self.cal
        if c.idle_margin_q8 <= 0 or g is None:
            return full
        return self._clamp_for(idle_torque_nm(c, abs(tf - g[2] * y)), full, hedge=False)

    def _ff(self, g: tuple[float, float, float] | None, tf: float, u: float, du: float) -> float:
        """The feed-forward law's torque: from its start to the desired acceleration's."""
        if g is None:
            return 0.0
        target = max(0.0, tf - g[2] * u + self._jwn(self.gear_raw) * du)
        return feedforward_along(self.cal, self.event_mode, self.event_steps, self.gear_raw,
                                 self.ff_start, target)

    def _gain(self, mode: int, t_steps: int) -> float:
        c = self.cal
        if c.schedule == SCHEDULE_PAPER and mode in (TIP_IN, TIP_IN_BACKLASH):
            if mode == TIP_IN:
                k0, knee, slope = c.sched_nobl_k0, c.sched_nobl_steps, c.sched_nobl_slope_q8
            else:
                k0, knee, slope = c.sched_bl_k0, c.sched_bl_steps, c.sched_bl_slope_q8
            k = k0 if t_steps <= knee else k0 + (t_steps - knee) * slope / 256.0
        else:
            k = {TIP_IN: c.gain_tip_in, TIP_IN_BACKLASH: c.gain_backlash,
                 TIP_OUT: c.gain_tip_out}.get(mode, 0)
        return min(max(k, 0.0), c.gain_max) * GAIN_LSB * self.gear_scale

    def _torque(self, k: float) -> float:
        if self.cal.gain_form == FORM_GAIN_AFTER:
            return max(0.0, k * self.integ)
        return max(0.0, self.integ)

    def _slip_error(self, slip_raw: int, reengaging: bool) -> float:
        """|slip| above the gear's micro-slip target, in slip LSB (falling to 0 re-engaging)."""
        c, gear = self.cal, self.cal.gear(self.gear_raw)
        target = c.slip_target_raw * (gear.slip_target_q8 if gear is not None else 256) / 256.0
        if reengaging:  # the gear's factor (Q8) on the fall's rate (Q16)
            target *= min(max(1.0 - self.steps * c.slip_release_q16 * (
                gear.slip_release_q8 if gear is not None else 256) / 2.0**24, 0.0), 1.0)
        return abs(slip_raw) - target

    def _slip_torque(self, slip_raw: int, reengaging: bool) -> float:
        return self._slip_error(slip_raw, reengaging) * self.cal.slip_kp_unm * UNM

    def _correction(self, k: float) -> float:
        """The feed-forward law's I-correction, either sign (N m)."""
        return k * self.integ if self.cal.gain_form == FORM_GAIN_AFTER else self.integ

    def _integrate(self, e: float, k: float, full: float, closing_fast: bool = False) -> None:
        if ((self.clamp_n >= full or closing_fast) and e > 0) or (self.tc_nm <= 0 and e < 0):
            return
        self.integ += (e * self.dt) if self.cal.gain_form == FORM_GAIN_AFTER else (
            k * e * self.dt)

    def _clamp_for(self, tc: float, full: float, hedge: bool = True) -> float:
        factor = hedged_friction(self.cal, self.friction, self.slipped) if hedge else self.friction
        applied = applied_friction(self.cal, factor)
        return min(max(tc * applied / (self.cal.mu_c_milli / 1000.0 * self.cal.vehicle[
            "clutch_radius_m"]), 0.0), full)

    def _learn_friction(self, x: EcuInputs, tf: float, slip_raw: int) -> None:
        """ecu.friction, in floats: last period's evidence, in events only (hedge handed over)."""
        if self.mode in _EVENT_MODES and not self.slipped and \
                abs(slip_raw) >= self.cal.friction_slip_min_raw:
            self.slipped, self.friction = True, hedged_friction(self.cal, self.friction, False)
        speed = x.engine_speed_raw * SLIP_LSB_RAD_S if x.engine_ok else None
        prev, self.speed_prev = self.speed_prev, speed
        if (self.seen_n is None or prev is None or speed is None or not x.actuator_ok or
                x.actuator_status_raw or self.mode not in _EVENT_MODES):
            return
        actual_n = min(max(x.clamp_actual_raw, 0), 65535) * CLAMP_LSB_N
        self.friction = learnt_friction(
            self.cal, self.friction, (self.tf_prev + tf) / 2.0, (speed - prev) / self.dt,
            (self.seen_n + actual_n) / 2.0, self.slip_prev_raw, slip_raw)

    def _signals(self, x: EcuInputs, ok: bool) -> tuple[float, float, float, float, int]:
        """Update the histories and counters; (y, y_pre, tf, u, slip_raw) of this period."""
        c = self.cal
        g = self._gains(x.gear_raw) if x.trans_ok else None
        w = (x.wheel_fl_raw + x.wheel_fr_raw) * _WHEEL_LSB
        self.wheel = self.wheel[1:] + [w if x.wheels_ok else self.wheel[-1]]
        self.pedal = self.pedal[1:] + [x.pedal_raw * 0.4 if x.pedal_ok else self.pedal[-1]]
        win = c.accel_window_steps
        span = win * self.dt
        y = (self.wheel[-1] - self.wheel[-1 - win]) / 2.0 / span
        y_pre = (self.wheel[win] - self.wheel[0]) / 2.0 / span
        tf = (x.engine_torque_raw - 1000) * 0.1
        self.torque = self.torque[1:] + [tf if x.engine_ok else self.torque[-1]]
        vehicle, rw = c.vehicle, c.vehicle["wheel_radius_m"]
        wheel = self.wheel[-1] / 2.0
        grade = x.grade_raw * 1e-4 if x.grade_ok else 0.0
        aero_k = 0.5 * vehicle["drag_coefficient"] * vehicle["frontal_area_m2"] * vehicle[
            "air_density_kg_m3"]
        tt = rw * (vehicle["rolling_coefficient"] * vehicle["mass_kg"] * vehicle["gravity_m_s2"]
                   + aero_k * (rw * wheel) ** 2
                   + vehicle["mass_kg"] * vehicle["gravity_m_s2"] * grade)
        u = g[0] * tf - g[1] * tt if g else 0.0
        slip_raw = x.engine_speed_raw - x.trans_speed_raw
        self.slip_raw = slip_raw
        self.lock_count = self.lock_count + 1 if abs(slip_raw) <= c.lock_slip_raw else 0
        dp = (self.pedal[-1] - self.pedal[0]) / 0.4
        th = c.pedal_rate_threshold_raw
        if dp >= th - 1e-9:
            self.debounce = self.debounce + 1 if self.debounce > 0 else 1
        elif dp <= -th + 1e-9:
            self.debounce = self.debounce - 1 if self.debounce < 0 else -1
        else:
            self.debounce = 0
        self.filled += 1 if ok else 0
        self.good = self.good + 1 if ok else 0
        self.steps += 1
        self.event_steps += 1
        return y, y_pre, tf, u, slip_raw

    def step(self, x: EcuInputs) -> ReferenceOutputs:
        c = self.cal
        full = c.clamp_max_raw * CLAMP_LSB_N
        ok = x.pedal_ok and x.engine_ok and x.wheels_ok and x.trans_ok
        g = self._gains(x.gear_raw) if x.trans_ok else None
        gear = c.gear(x.gear_raw) if x.trans_ok else None
        (self.gear_scale, self.slip_scale, self.du_share, self.j_share,
         self.up_share) = gear_factors(gear)
        self.gear_raw = x.gear_raw
        y, y_pre, tf, u, slip_raw = self._signals(x, ok)
        self._learn_friction(x, tf, slip_raw)
        ramp_n = c.clamp_ramp_raw * CLAMP_LSB_N
        if not ok and self.mode != INIT:
            if self.mode != FAULT:
                self.mode, self.steps = FAULT, 0
            self.integ, self.tc_nm, self.du, self.ramping, self.feedforward = 0, 0, 0, False, False
            self.clamp_n = min(self.clamp_n + ramp_n, full)
        elif self.mode == INIT:
            self.clamp_n = full
            if ok and self.filled >= len(self.wheel):
                self.mode, self.steps = IDLE, 0
        elif self.mode == FAULT:
            self.clamp_n = min(self.clamp_n + ramp_n, full)
            if self.good >= c.recover_steps and self.clamp_n >= full:
                self.mode, self.steps = IDLE, 0
        elif self.mode == IDLE:
            self._idle(g, y, y_pre, tf, u, full)
        elif self.mode in (TIP_IN, TIP_IN_BACKLASH, TIP_OUT):
            self._control(g, y, tf, u, full)
        elif self.mode == REENGAGE:
            self._reengage(g, y, tf, u, slip_raw, full)
        self.tf_prev = tf
        self.slip_prev_raw = slip_raw
        if self.mode in (IDLE, INIT, FAULT):
            self.gain = self.tc_nm = 0.0
        limit = ACCEL_LIMIT * ACCEL_LSB  # what the frame's signal can carry
        request = self.clamp_n
        event = self.mode in _EVENT_MODES
        actual = min(max(x.clamp_actual_raw, 0), 65535) * CLAMP_LSB_N
        if x.actuator_ok and x.actuator_status_raw == 0 and event:
            self._learn_actuator(actual)
            if self._slow_actuator():  # the servo
                request = min(max(request + c.actuator_kf_q8 / 256.0 * (request - actual),
                                  0.0), full)
        else:
            self.seen_n = None
        self.sent_n = request
        return ReferenceOutputs(self.mode, request, self.gain, self.tc_nm,
                                min(max(u, -limit), limit), min(max(y, -limit), limit), slip_raw)

    def _learn_actuator(self, actual_n: float) -> None:
        """The measured force's moves and the errors behind them, through events."""
        if self.seen_n is not None:
            self.moved_n += abs(actual_n - self.seen_n)
            self.lag_n += abs(min(self.sent_n, 65535 * CLAMP_LSB_N) - self.seen_n)
            if max(self.moved_n, self.lag_n) > RESPONSE_SUM_MAX * CLAMP_LSB_N:
                self.moved_n, self.lag_n = self.moved_n / 2, self.lag_n / 2
        self.seen_n = actual_n

    def _slow_actuator(self) -> bool:
        """It moves less than the gate's fraction of its error per period."""
        c = self.cal
        return (c.actuator_kf_q8 > 0 and self.moved_n >= c.servo_evidence_raw * CLAMP_LSB_N
                and self.moved_n < self.lag_n * c.servo_gate_q8 / 256.0)

    def _idle(self, g: tuple[float, float, float] | None, y: float, y_pre: float, tf: float,
              u: float, full: float) -> None:
        c = self.cal
        self.clamp_n = self._idle_clamp(g, tf, y, full)
        if g is None:
            return
        if self.debounce >= c.debounce_steps:
            thr = c.backlash_accel_threshold * ACCEL_LSB
            event = TIP_IN if y_pre > thr + 1e-9 else TIP_IN_BACKLASH
        elif self.debounce <= -(c.tip_out_debounce_steps or c.debounce_steps):
            event = TIP_OUT
        else:
            return
        change, follow = self.torque[-1] - self.torque[0], c.torque_follow_cnm * 0.01  # it follows
        if (change > -follow + 1e-9) if event == TIP_OUT else (change < follow - 1e-9):
            return
        self.mode, self.steps, self.event_mode, self.event_steps = event, 0, event, 0
        self.event_tf, self.slipped = self.torque[0], False  # N m before it; friction hedged
        k = self.gain = self._gain(event, 0)
        if c.law == LAW_FEEDFORWARD:
            start = feedforward_start(c, event, self.gear_raw)
            self.tc_nm = self.ff_start = max(0.0, tf - g[2] * y) * start / 256.0
            self.integ, self.feedforward, self.ramping, self.du = 0.0, False, False, 0.0
            self.clamp_n = self._clamp_for(self.tc_nm, full)
            return
        self.feedforward = event == TIP_OUT
        tc = self._feedforward(tf, u, g) if event == TIP_OUT else max(0.0, tf - g[2] * y)
        self.integ = tc / k if self.cal.gain_form == FORM_GAIN_AFTER and k > 0 else tc
        self.tc_nm = self._torque(k)
        self.clamp_n = self._clamp_for(self.tc_nm, full)
        self.ramping, self.du = False, 0.0

    def _control(self, g: tuple[float, float, float] | None, y: float, tf: float, u: float,
                 full: float) -> None:
        c = self.cal
        k = self.gain = self._gain(self.mode, self.steps)
        if c.law == LAW_FEEDFORWARD:
            settled = (self.event_steps - c.accel_window_steps) * feedforward_ramp(
                c, self.event_mode, self.gear_raw) >= 65536
            self._integrate(u - y if settled else 0.0, k, full,
                            closing_too_fast(c, self.slip_prev_raw, self.slip_raw, None, self.dt))
            ff = self._ff(g, tf, u, 0.0)
            ahead = self.event_mode != TIP_OUT and y > u and not self._slow_actuator()
            push = slip_push_nm(c, self._slip_torque(self.slip_raw, False), ff, ahead)
            self.tc_nm = max(0.0, ff + push + self._correction(k))
        elif self.feedforward and (tf - self.tf_prev < -c.torque_settled_cnm * 0.01
                                 or self.steps <= c.debounce_steps):
            tc = self._feedforward(tf, u, g) if g else 0.0
            self.integ = tc / k if self.cal.gain_form == FORM_GAIN_AFTER and k > 0 else tc
        else:
            self.feedforward = False
            self._integrate(u - y, k, full)
        if c.law != LAW_FEEDFORWARD:
            self.tc_nm = self._torque(k)
        self.clamp_n = self._clamp_for(self.tc_nm, full)
        if self.steps >= control_periods(c, self.event_mode, tf - self.event_tf, self.gear_raw):
            self.mode, self.steps, self.du, self.close_p = REENGAGE, 0, 0.0, 0.0
            self.close_from = min(abs(self.slip_raw), 32767)
            self.ramping = lock_confirmed(c, self.lock_count, self.slip_raw)

    def _reengage(self, g: tuple[float, float, float] | None, y: float, tf: float, u: float,
                  slip_raw: int, full: float) -> None:
        c = self.cal
        k = self.gain = self._gain(self.event_mode, self.event_steps)
        overdue = self.steps >= c.reengage_timeout_steps
        self.ramping = self.ramping or overdue
        if self.ramping:
            target = full if overdue else self._idle_clamp(g, tf, y, full)
            self.clamp_n = min(self.clamp_n + c.clamp_ramp_raw * CLAMP_LSB_N,
                               max(target, self.clamp_n))
            if self.clamp_n >= target - 1e-9 and (
                    not overdue or self.lock_count >= c.lock_confirm_steps):
                self.mode, self.steps, self.integ, self.tc_nm = IDLE, 0, 0.0, 0.0
                self.ramping = False
            return
        rate = c.reengage_du_rate * ACCEL_LSB
        if self.steps >= c.reengage_escalate_steps:
            self.du += rate
        else:
            low = abs(slip_raw) <= c.reengage_slip_low_raw
            target = (c.reengage_du_min if low else c.reengage_du_max) * ACCEL_LSB
            self.du = min(max(target, self.du - rate), self.du + rate)
        late = False  # a planned closing past its plan (controller.lock_confirmed)
        if c.law == LAW_FEEDFORWARD and c.close_plan_steps > 0 and self.event_mode != TIP_OUT:
            behind, push, past, self.close_p = planned_push(
                c, self.steps, self.event_steps, self.close_from, slip_raw,
                (self.moved_n, self.lag_n), self.j_share, tf - self.event_tf,
                applied_friction(c, self.friction), self.close_p, self.up_share)
            late = behind >= abs(slip_raw)  # the planned slip is 0
            self._integrate(behind * ACCEL_LSB * self.slip_scale, k, full)
            share = offset_share(c, self.du_share, late, past)  # the offset's share
            self.tc_nm = max(0.0, self._ff(g, tf, u, self.du * share) + push + self._correction(k))
        else:
            self._integrate(self._slip_error(slip_raw, True) * ACCEL_LSB * self.slip_scale
                            if c.law == LAW_FEEDFORWARD else u + self.du - y, k, full,
                            closing_too_fast(c, self.slip_prev_raw, slip_raw, self.steps,
                                             self.dt))
            self.tc_nm = (max(0.0, self._ff(g, tf, u, self.du)
                              + self._slip_torque(slip_raw, True) + self._correction(k))
                          if c.law == LAW_FEEDFORWARD else self._torque(k))
        self.clamp_n = self._clamp_for(self.tc_nm, full)
        self.ramping = lock_confirmed(c, self.lock_count, slip_raw, late) or self.clamp_n >= full

    def _feedforward(self, tf: float, u: float, g: tuple[float, float, float]) -> float:
        return max(0.0, (tf - g[2] * u) * self.cal.tip_out_margin_q8 / 256.0)

