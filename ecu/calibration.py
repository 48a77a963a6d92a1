"""Offline calibration: the vehicle's physical parameters in, the integer constants of the step out.

Floats live here and only here. :func:`calibrate` turns a :class:`VehicleData` (handed over by
the harness; the ECU never imports the plant) and a task period into a :class:`Calibration`: a
frozen dataclass of ints a calibration engineer can print, save as JSON, edit and load back.

Internal units of the core (chosen so the DBC's raw values feed it directly):

=================  ============================  =========================================
quantity           unit (1 LSB)                  why
=================  ============================  =========================================
wheel speed sum    0.00125 rad/s (FL+FR raw)     keeps both sensors' LSBs, no halving
acceleration       0.001 rad/s^2                 = CLUTCH_DIAG AccelDesired/Measured LSB
torque             1e-6 N m (uNm)                integrates K*e*T exactly at 5 and 10 ms
torque (inputs)    0.01 N m (cNm)                10x the EMS torque LSB, room for gains
gain K             0.1 N m s/rad                 = CLUTCH_STATUS ControllerGain LSB
clamp force        0.1 N                         = CLUTCH_REQ ClampForceReq LSB
slip               0.25 rpm                      = EngineSpeed and TransInputSpeed LSB
time               task periods (steps)          no clock in the core
=================  ============================  =========================================

Every value the paper does not give is chosen here once, with its reason in a comment.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from ecu.closing_constants import closing_constants
from ecu.event_constants import event_constants
from ecu.friction_constants import friction_constants
from ecu.gear_cal import GearCal
from ecu.gear_choices import feedforward_gears
from ecu.limits import LIMITS, CalibrationError, check, check_choices
from ecu.units import ACCEL_LSB, CLAMP_LSB_N, CNM, GAIN_LSB, GRADE_LSB_RAD, UNM, WHEEL_SUM_LSB_RAD_S

__all__ = ["LIMITS", "Calibration", "CalibrationError", "GearCal", "VehicleData", "calibrate",
           "check", "desired_accel_gains"]

# schedules and gain forms (ints so the core compares ints)
SCHEDULE_CONSTANT = 0
SCHEDULE_PAPER = 1
FORM_GAIN_INSIDE = 0  # Tc = integral of K(t)*e dt
FORM_GAIN_AFTER = 1  # Tc = K(t) * integral of e dt
LAW_PAPER = 0  # Tc from the I-law alone, started at the torque the locked clutch carries
LAW_FEEDFORWARD = 1  # Tc = the torque that gives the desired acceleration + an I-correction
IDLE_SUM = 0  # idle clamp: margin x carried + offset
IDLE_LARGER = 1  # the larger of margin x carried + 2 N m and carried + offset

#: s of actuator lag + sensing delay above which the servo acts: a 2 ms actuator rings with
#: it, 20 ms behind 10 ms gains nothing, 50 ms gains (measured on the matrix: docs/ecu.md)
SERVO_MIN_LAG_S = 0.05


@dataclass(frozen=True)
class VehicleData:
    """Physical data the calibration needs (SI units); the harness fills it from the plant's
    parameters, a calibration engineer from the vehicle's data sheet."""

    flywheel_inertia_kg_m2: float
    wheel_inertia_kg_m2: float  # per driven wheel
    mass_kg: float
    wheel_radius_m: float
    rolling_coefficient: float
    drag_coefficient: float
    frontal_area_m2: float
    air_density_kg_m3: float
    gravity_m_s2: float
    gear_ratios: dict[int, float]
    clutch_radius_m: float
    clamp_force_max_n: float
    clutch_mu_stick: float  # the facing's mu(s) = slip + (stick - slip) exp(-3 s / speed),
    clutch_mu_slip: float  # Eq. 10 (the friction learnt in events follows it)
    stribeck_speed_rad_s: float

    @property
    def vehicle_inertia_kg_m2(self) -> float:
        """Ic = 2*Iw + m*rw^2 (Eq. 16)."""
        return 2.0 * self.wheel_inertia_kg_m2 + self.mass_kg * self.wheel_radius_m**2


def desired_accel_gains(v: VehicleData, gear: int) -> tuple[float, float]:
    """DC gains of the design model (Eqs. 31-32) for ``gear``: (y/Tf, y/Tt) in
    (rad/s^2)/(N m), y/Tt negative. At s = 0 the shaft is rigid, so they are the rigid-body
    gains n/(If n^2 + Ic) and -1/(If n^2 + Ic), the exact limits of Eqs. 29-30."""
    n = v.gear_ratios[gear]
    j = v.flywheel_inertia_kg_m2 * n * n + v.vehicle_inertia_kg_m2
    return n / j, -1.0 / j


@dataclass(frozen=True)
class Calibration:
    """Integer constants of the ECU step. ``task_period_us`` fixes every per-step value."""

    task_period_us: int
    gears: tuple[GearCal, ...]
    # measured acceleration: difference of wheel-speed sums over a fixed 40 ms window
    accel_window_steps: int
    accel_gain_q8: int  # mrad/s^2 per wheel-sum LSB of difference, Q8
    # load torque Tt = rolling + aero*w^2 + grade (cNm)
    rolling_torque_cnm: int
    aero_q40: int  # cNm per (wheel-sum LSB)^2, Q40
    grade_q8: int  # cNm per RoadGradient LSB, Q8
    # controller gains, 0.1 N m s/rad
    gain_tip_in: int
    gain_backlash: int
    gain_tip_out: int
    gain_max: int
    schedule: int  # SCHEDULE_CONSTANT or SCHEDULE_PAPER
    gain_form: int  # FORM_GAIN_INSIDE or FORM_GAIN_AFTER
    sched_nobl_k0: int  # Eq. 35
    sched_nobl_steps: int
    sched_nobl_slope_q8: int  # gain LSB per step, Q8
    sched_bl_k0: int  # Eq. 36
    sched_bl_steps: int
    sched_bl_slope_q8: int
    dt_q8: int  # task period / 10 ms, Q8 (K*e*T in uNm)
    clamp_per_unm_q32: int  # clamp command (Eq. 20): 0.1 N per uNm of Tc, 1e-5/(mu_c*r_c), Q32
    clamp_max_raw: int
    mu_c_milli: int  # the mu_c used, for the record
    # mode detection
    pedal_window_steps: int
    pedal_rate_threshold_raw: int  # pedal LSBs within the window
    debounce_steps: int
    backlash_accel_threshold: int  # mrad/s^2: pre-event y at or below -> backlash mode
    control_steps: int  # steps of I-control before re-engagement (fewer for a large tip-in:
    # controller.control_steps_for)
    tip_out_margin_q8: int  # tip-out capacity / locked torque while the torque falls, Q8
    torque_settled_cnm: int  # engine torque change per step below which it has settled
    torque_follow_cnm: int  # a pedal event's engine torque change over the event window
    reengage_du_max: int  # re-engagement, mrad/s^2
    reengage_du_min: int
    reengage_slip_low_raw: int  # slip below which du drops to du_min
    reengage_du_rate: int  # mrad/s^2 per step
    lock_slip_raw: int
    lock_confirm_steps: int
    clamp_ramp_raw: int  # clamp rise per step back to full
    reengage_escalate_steps: int
    # overdue for good: the clamp ramps to full whatever the law and gains, so relock is
    # bounded for every calibration :func:`check` accepts
    reengage_timeout_steps: int
    recover_steps: int  # fault handling
    vehicle: dict[str, Any] = field(default_factory=dict)  # the physical data, for the record
    law: int = 0  # LAW_PAPER (the paper's I-law) or LAW_FEEDFORWARD (_feedforward_law)
    # idle clamp (controller.idle_clamp): 0 = full clamp (the paper); idle_form IDLE_SUM or
    # IDLE_LARGER; a tip-out starts after tip_out_debounce_steps windows (0: debounce_steps)
    idle_margin_q8: int = 0
    idle_offset_unm: int = 0
    idle_form: int = 0
    tip_out_debounce_steps: int = 0
    # feed-forward law: at the event the clutch torque drops to ff_start_q8 (Q8) of what it
    # carries (it slips at once), then ramps to the desired acceleration's (Q16 per step);
    # ff_rise_unm > 0: a tip-in's rises by at most that per step (the ramp then times the I-law)
    ff_start_q8: int = 256
    ff_ramp_q16: int = 65536
    ff_rise_unm: int = 0
    # ... and for a tip-out: 0 opens the clutch as the torque falls, so the shaft unwinds
    # without crossing its backlash (12.5 -> 3.9 % with the paper's I-law, measured)
    ff_start_tip_out_q8: int = 256
    ff_ramp_tip_out_q16: int = 65536
    # micro-slip (controller.slip_torque): the clutch slips through the event as a torque
    # source; in REENGAGE the target falls to 0 by slip_release_q16 of itself per step
    slip_target_raw: int = 0
    slip_kp_unm: int = 0
    slip_release_q16: int = 65536
    slip_push_max_q8: int = 0  # controller.slip_push: 0 = no limit
    slip_push_ahead_q8: int = 0  # ... in a tip-in ahead of its target (a fast actuator): 0 = same
    # a tip-in's control shortens a period per control_cnm_per_step (0: never) of its torque
    # step above control_knee_cnm, to control_min_steps (controller.control_steps_for)
    control_knee_cnm: int = 0
    control_cnm_per_step: int = 0
    control_min_steps: int = 0
    # clamp-force servo (controller.servo_command, servo_engaged): 0 is open loop
    actuator_kf_q8: int = 0
    servo_gate_q8: int = 0
    servo_evidence_raw: int = 1000
    # the I-correction holds while the slip closes faster (slip LSB per period, 0: never):
    # controller.closing_too_fast
    close_rate_control_raw: int = 0
    close_rate_reengage_raw: int = 0
    close_rate_rise_q8: int = 0
    # a tip-in's planned closing (controller.closing_plan, ecu.closing_constants; plan 0: off)
    close_plan_steps: int = 0
    close_start_steps: int = 0
    close_up_steps: int = 0
    close_land_steps: int = 0
    close_du_slew_steps: int = 0  # the offset's share rises to all of it past the plan
    close_slow_excess_q12: int = 0  # behind a slow actuator, the excess's share of the step
    close_plan_slow_steps: int = 0  # ... and the longest plan then (planned_closing)
    close_slow_q8: int = 0  # ... for an actuator following less of its error per period
    close_slow_from_q8: int = 0  # ... part of it below this share (0: none)
    close_weak_excess_q12: int = 0  # on a clutch found weak, the excess's share of the step
    close_weak_span_q12: int = 0  # ... all of it once the learnt factor is 1 + this (0: off)
    close_kp_unm: int = 0
    close_kp_quick_unm: int = 0
    close_quick_lag_q8: int = 0  # ... its P-term's first-order lag per period (0: none)
    close_quick_q8: int = 0
    # the ramp to the idle clamp waits for the slip within lock_exact_raw of 0, or for
    # lock_settle_steps inside the lock band (controller.lock_confirmed; 0: the band will do)
    lock_exact_raw: int = 0
    lock_settle_steps: int = 0
    # the friction learnt in events (ecu.friction, _friction_learning): rate 0 = never
    friction_rate_q8: int = 0
    friction_slip_min_raw: int = 76
    friction_if_unm: int = 0
    friction_stribeck_q16: int = 0
    friction_deadband_q12: int = 0
    friction_hedge_q12: int = 4096  # the factor's share until an event slips (4096: none)

    def __post_init__(self) -> None:
        check(self)

    def gear(self, gear_raw: int) -> GearCal | None:
        return next((g for g in self.gears if g.gear == gear_raw), None)

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(self.to_json() + "\n", encoding="utf-8")

    @classmethod
    def from_json(cls, text: str) -> Calibration:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CalibrationError(f"calibration: not valid JSON ({exc})") from None
        names = {f.name for f in fields(cls)}
        if not isinstance(data, dict) or set(data) - names or names - set(data) - {"vehicle"}:
            raise CalibrationError(f"calibration: expected exactly the fields "
                                   f"{', '.join(sorted(names))}")
        try:
            gears = tuple(GearCal(**g) for g in data.pop("gears"))
        except TypeError as exc:
            raise CalibrationError(f"calibration gears: {exc}") from None
        for key, val in data.items():
            if key != "vehicle" and (not isinstance(val, int) or isinstance(val, bool)):
                raise CalibrationError(f"calibration {key} = {val!r}: expected an integer")
        return cls(gears=gears, **data)

    @classmethod
    def load(cls, path: str | Path) -> Calibration:
        return cls.from_json(Path(path).read_text(encoding="utf-8"))

    def with_changes(self, **changes: Any) -> Calibration:
        unknown = sorted(set(changes) - {f.name for f in fields(self)})
        if unknown:
            raise CalibrationError(f"unknown calibration field(s) {', '.join(unknown)}")
        return replace(self, **changes)


def _q(x: float, bits: int) -> int:
    return int(round(x * (1 << bits)))


def calibrate(v: VehicleData, task_period_s: float = 0.010, *, mu_c: float = 0.30,
              schedule: str = "paper", gain_form: str = "after",
              gain: float | None = None, law: str = "paper") -> Calibration:
    """Integer constants for task period ``task_period_s`` (10 ms default; 5 ms supported).

    ``gain`` (N m s/rad) overrides the three constant gains at once (a sweep's knob);
    ``schedule`` is ``paper`` (Eqs. 35-36 for the tip-ins) or ``constant``; ``gain_form`` is
    ``after`` (Tc = K(t)*integral e, the default: it is the one that cuts slip area, see the
    README) or ``inside`` (Tc = integral K(t)*e). ``law`` is ``paper`` (the paper's
    controller: full clamp at idle, the I-law alone, one gain table for every gear) or
    ``feedforward`` (:func:`_feedforward_law`)."""
    check_choices(task_period_s, schedule, gain_form)
    if law not in ("paper", "feedforward"):
        raise CalibrationError(f"law {law!r}: expected paper or feedforward")
    robust = law == "feedforward"

    steps_per_s = 1.0 / task_period_s

    def steps(seconds: float) -> int:
        return max(1, int(round(seconds * steps_per_s)))

    window = steps(0.040)  # 40 ms: 0.01 m/s^2 per LSB of noise, 20 ms lag (19 deg at 2.6 Hz)
    rw = v.wheel_radius_m
    aero_k = 0.5 * v.drag_coefficient * v.frontal_area_m2 * v.air_density_kg_m3
    k_const = None if gain is None else int(round(gain / GAIN_LSB))
    if k_const is not None and not 0 <= k_const <= 20000:
        raise CalibrationError(f"gain {gain}: expected 0 to 2000 N m s/rad")
    cal = Calibration(
        task_period_us=int(round(task_period_s * 1e6)),
        gears=_gear_table(v, gear_scaling=robust),
        accel_window_steps=window,
        accel_gain_q8=_q(WHEEL_SUM_LSB_RAD_S / (window * task_period_s) / ACCEL_LSB, 8),
        rolling_torque_cnm=int(round(rw * v.rolling_coefficient * v.mass_kg * v.gravity_m_s2
                                     / CNM)),
        aero_q40=_q(rw * aero_k * (rw * WHEEL_SUM_LSB_RAD_S) ** 2 / CNM, 40),
        grade_q8=_q(rw * v.mass_kg * v.gravity_m_s2 * GRADE_LSB_RAD / CNM, 8),
        gain_tip_in=2500 if k_const is None else k_const,  # paper: K = 250 (Figs. 14-17)
        gain_backlash=1500 if k_const is None else k_const,  # paper: K = 150 (Figs. 18-22)
        gain_tip_out=200 if k_const is None else k_const,  # paper: K = 20 (Figs. 23-27)
        # K*n/Ic*T must stay well below 1 with the 40 ms filter's lag: 500 gives 0.45 at 10 ms
        gain_max=5000,
        schedule=SCHEDULE_PAPER if schedule == "paper" else SCHEDULE_CONSTANT,
        gain_form=FORM_GAIN_AFTER if gain_form == "after" else FORM_GAIN_INSIDE,
        sched_nobl_k0=2350, sched_nobl_steps=steps(0.30),  # Eq. 35
        sched_nobl_slope_q8=_q(400.0 / GAIN_LSB * task_period_s, 8),
        sched_bl_k0=1250, sched_bl_steps=steps(0.15),  # Eq. 36
        sched_bl_slope_q8=_q(300.0 / GAIN_LSB * task_period_s, 8),
        dt_q8=_q(task_period_s / 0.010, 8),
        clamp_per_unm_q32=_q(UNM / (mu_c * v.clutch_radius_m) / CLAMP_LSB_N, 32),
        clamp_max_raw=int(round(v.clamp_force_max_n / CLAMP_LSB_N)),
        mu_c_milli=int(round(mu_c * 1000)),
        **event_constants(steps, task_period_s),
        # JSON's form (object keys are strings), so a saved and loaded calibration is equal
        vehicle={k: ({str(g): r for g, r in val.items()} if isinstance(val, dict) else val)
                 for k, val in asdict(v).items()},
    )
    return _feedforward_law(cal, k_const) if robust else cal


def _feedforward_law(cal: Calibration, k_const: int | None) -> Calibration:
    """The feed-forward law's choices.

    The clutch torque is the one that gives the desired acceleration while the clutch slips,
    so the I-law only corrects the model's errors (mass, grade, friction) with a gain low
    enough for the loop's delays (window ~20 ms, sampling 10 ms, actuator lag up to 0.1 s).
    Found by ``hil tune --seed 1 --budget 600`` (docs/tune), the rest swept on the whole
    matrix (docs/ecu.md). At 10 ms."""
    k = 145 if k_const is None else k_const  # 14.5 N m s/rad, 1st gear (x n1/n per gear)
    per = cal.task_period_us / 10_000  # 1.0 at the 10 ms the tuner ran at

    def rate(q16: int) -> int:  # a fraction per step
        return max(1, int(round(q16 * per)))

    return replace(
        cal, gears=feedforward_gears(cal.gears), law=LAW_FEEDFORWARD, schedule=SCHEDULE_CONSTANT,
        gain_tip_in=k, gain_backlash=k, gain_tip_out=k,
        idle_margin_q8=305, idle_offset_unm=6_938_802,  # 1.19 x the carried torque + 6.9 N m
        # ... the larger of the two: the margin covers the friction, the offset the torque's
        # rise before an event starts, both and not their sum (docs/ecu.md)
        idle_form=IDLE_LARGER,
        tip_out_debounce_steps=1,  # the engine torque's fall confirms a tip-out: 10 ms sooner
        ff_start_q8=148, ff_ramp_q16=rate(8_697),  # tip-in: from 0.58 x carried, 75 ms ramp
        ff_start_tip_out_q8=23, ff_ramp_tip_out_q16=rate(4_369),  # 0.09 x, 0.15 s (docs/ecu.md)
        reengage_du_max=50, reengage_du_min=50,  # 0.05 rad/s^2 while closing
        control_steps=max(1, int(round(80 / per))),  # 0.8 s of control before re-engaging
        slip_target_raw=326, slip_kp_unm=10_653,  # 8.5 rad/s micro-slip, 0.41 N m per rad/s
        slip_release_q16=rate(2_997),  # the micro-slip target falls to 0 over 0.22 s
        slip_push_max_q8=16,  # 6.25 %: swept on the matrix (docs/ecu.md)
        slip_push_ahead_q8=10,  # 3.9 % once the car is above u: swept on the matrix (docs/ecu.md)
        # a tip-in's step above 40 N m (T50's: no hump margin) ends control a period earlier
        # per 6 N m, to 0.60 s: a larger slip, a larger hump budget (docs/ecu.md)
        control_knee_cnm=4000, control_cnm_per_step=max(1, int(round(600 * per))),
        control_min_steps=max(1, int(round(60 / per))),
        actuator_kf_q8=384,  # 1.5: a 0.1 s actuator then follows like 40 ms
        servo_gate_q8=_q(cal.task_period_us * 1e-6 / SERVO_MIN_LAG_S, 8),
        servo_evidence_raw=1000,  # 100 N moved: a period's delay makes one step look stuck
        # 5.2 rad/s^2 (If*r = 0.9 N m) in control and re-engaging, rising 22.5 rad/s^3 (hil
        # tune; swept on the matrix at 26 rad/s^2 re-engaging, docs/ecu.md)
        close_rate_control_raw=rate(2), close_rate_reengage_raw=rate(2),
        close_rate_rise_q8=max(1, int(round(22 * per * per))),
        **friction_constants(cal.vehicle, cal.task_period_us * 1e-6),
        **closing_constants(lambda s: max(1, int(round(s * 100 / per))), per * 0.010),
    )


def _gear_table(v: VehicleData, gear_scaling: bool = False) -> tuple[GearCal, ...]:
    """Each gear's desired-acceleration gains (Eq. 25), If*n for the bumpless start and its
    gain factor (1.0 in every gear without ``gear_scaling``: the paper's single table)."""
    gears = []
    n_low = v.gear_ratios[min(v.gear_ratios)]
    for g in sorted(v.gear_ratios):
        gf, gt = desired_accel_gains(v, g)
        jc = v.vehicle_inertia_kg_m2 / v.gear_ratios[g] ** 2  # the car's side through n
        gears.append(GearCal(
            gear=g,
            gf_q16=_q(gf * CNM / ACCEL_LSB, 16),
            gt_q16=_q(-gt * CNM / ACCEL_LSB, 16),
            ifn_q8=_q(v.flywheel_inertia_kg_m2 * v.gear_ratios[g] * ACCEL_LSB / UNM, 8),
            gain_scale_q8=_q(n_low / v.gear_ratios[g], 8) if gear_scaling else 256,
            slip_scale_q8=_q(v.gear_ratios[g] / n_low, 8) if gear_scaling else 256,
            jwn_q8=_q(v.vehicle_inertia_kg_m2 / v.gear_ratios[g] * ACCEL_LSB / UNM, 8),
            close_j_q8=_q(jc / (v.flywheel_inertia_kg_m2 + jc), 8),
        ))
    return tuple(gears)
