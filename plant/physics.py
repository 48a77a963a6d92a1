"""The full nonlinear driveline (SPEC §2, paper Eqs. 1-12) as one pure fixed-step function.

``step(state, inputs, model)`` returns the next :class:`PlantState` and a :class:`Truth` record of
what a test bench would measure inside the car. No I/O, no clock: time advances by
``model.step_s`` per call.

Bodies, all speeds in rad/s, the transmission and wheels on the wheel side of the ratio n:
engine+flywheel ``omega_e`` -- dry clutch -- transmission ``omega_t`` -- driveshaft (ks, cs, dead
zone 2*alpha) -- both wheels ``omega_w`` -- tyres (magic formula on slip S) -- vehicle ``v``.

Numerical choices (why the step is stable, does not chatter, and conserves energy):

* **Clutch: friction-mode state machine, not a stick spring.** The paper's reset integrator
  (Haessig & Friedland) holds the stick phase with a spring Kstick between If and It; It seen
  from the clutch is It/n^2 ~ 6e-5 kg m^2, so any Kstick stiff enough to hold is far beyond a
  1 ms step. We take its limit Kstick -> infinity, as Modelica's ``Rotational.Components.Clutch``
  and Simscape's friction clutch do: while *locked*, engine and transmission are one body
  (If*n^2 + It) and the torque the clutch must carry is solved from the engine's torque balance.
  The clutch unlocks only when that torque exceeds the static capacity mu_stick*Fn*rc, with the
  slip direction of the excess; while *slipping* it carries mu(|slip|)*Fn*rc*sign(slip) with the
  paper's Stribeck curve (Eq. 10) and locks again in the step where the slip changes sign,
  merging the two bodies with conserved angular momentum. A locked clutch therefore stays
  exactly locked (no creeping slip) and there is no stick-slip chatter: there is no spring.
* **Implicit where stiff, exact where conservative.** The transmission alone (It = 0.01) on the
  shaft rings at ~130 Hz and its damping cs/It = 9000 1/s, and the tyre's slip stiffness over the
  wheel inertia is ~1000-10000 1/s: explicit Euler at 1 ms would explode. Each step solves one
  3x3 tridiagonal linear system (transmission, wheel, vehicle; closed form, no numpy) in which
  the shaft spring is taken at the step's midpoint twist (implicit midpoint: a linear
  spring-mass conserves its energy exactly, no numerical damping of the shuffle), and the shaft
  damper, transmission loss and tyre force at the step's end (backward Euler, linearised about
  the step's start: dissipative terms stay dissipative for any step). Aero and rolling forces,
  slow and smooth, are explicit.
* **Backlash as Modelica's ElastoBacklash.** Inside the gap the shaft carries no torque; in
  contact the spring-damper torque is not allowed to change sign (the damper never pulls the
  teeth apart): if the solved torque has the wrong sign the step is solved again with the shaft
  open.
* The actuator is a first-order lag discretised exactly (a lag of ``tau`` over ``h``), then rate-
  and range-limited.

Limits: one equivalent friction surface; both wheels one state; the tyre has no relaxation
length; the lock test uses the step-end slip, so a lock-up is resolved to one step (1 ms).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from plant.model import PlantModel, StepConstants
from plant.params import DrivelineParams

__all__ = [
    "PlantInputs",
    "PlantModel",
    "PlantState",
    "StepConstants",
    "Truth",
    "magic_formula_force_n",
    "stribeck_mu",
    "step",
    "step_flat",
    "tyre_slip",
]


class PlantState(NamedTuple):
    """Integrated state. ``slip_dir`` is +1/-1 while slipping (sign of omega_e - n*omega_t).

    The three records here are named tuples, not frozen dataclasses: just as immutable, and
    built ~4x faster (a frozen dataclass sets each field through ``object.__setattr__``), which
    is a third of a plant step."""

    t_s: float
    omega_e_rad_s: float
    omega_t_rad_s: float
    shaft_twist_rad: float  # theta_t - theta_w, Eq. 12
    omega_w_rad_s: float
    v_m_s: float
    clamp_force_n: float
    locked: bool
    slip_dir: int = 1
    distance_m: float = 0.0


class PlantInputs(NamedTuple):
    """What drives the plant for one step."""

    engine_torque_nm: float  # Tf, demanded; the rev limiter may cut it
    clamp_force_cmd_n: float  # actuator demand Nc
    grade_rad: float = 0.0  # beta, positive uphill


class Truth(NamedTuple):
    """Quantities inside the car over the step just taken (for analysis, not for the ECU)."""

    engine_torque_nm: float  # Tf actually produced
    clutch_torque_nm: float  # Tc, engine side
    shaft_torque_nm: float  # Td, both shafts
    tyre_force_n: float  # Ft, both tyres
    accel_m_s2: float  # vehicle acceleration over the step
    slip_rad_s: float  # omega_e - n*omega_t at the step's end
    tyre_slip: float  # S, Eq. 8
    backlash_contact: int  # +1 drive flank, -1 coast flank, 0 inside the gap
    clutch_loss_w: float  # friction power dissipated in the clutch
    tyre_loss_w: float  # power dissipated by tyre slip


#: what the public formulas read their coefficients from (the same field names in both)
Params = DrivelineParams | StepConstants


def stribeck_mu(slip_speed_rad_s: float, p: Params, mu_scale: float = 1.0) -> float:
    """Kinetic friction coefficient at |slip| (Eq. 10); equals mu_stick at zero slip."""
    s = abs(slip_speed_rad_s)
    return mu_scale * (p.mu_slip + (p.mu_stick - p.mu_slip) *
                       math.exp(-3.0 * s / p.stribeck_speed_rad_s) + p.mu_viscous_s_rad * s)


def tyre_slip(omega_w_rad_s: float, v_m_s: float, p: Params) -> float:
    """Longitudinal slip S (Eq. 8), signed: positive in traction. The denominator is the larger
    of the two speeds, floored so S stays finite at standstill."""
    vw = p.wheel_radius_m * omega_w_rad_s
    return (vw - v_m_s) / max(abs(vw), abs(v_m_s), p.tyre_slip_speed_floor_m_s)


def magic_formula_force_n(slip: float, fz_n: float, p: Params) -> float:
    """Pacejka magic formula Ft = D sin(C atan(B S - E (B S - atan(B S)))), D = mu*Fz."""
    bs = p.tyre_b * slip
    return p.tyre_mu * fz_n * math.sin(p.tyre_c * math.atan(bs - p.tyre_e * (bs - math.atan(bs))))


def _magic_formula_slope(slip: float, fz_n: float, p: Params) -> float:
    """dFt/dS, analytic."""
    b, c, e = p.tyre_b, p.tyre_c, p.tyre_e
    bs = b * slip
    phi = bs - e * (bs - math.atan(bs))
    dphi = b * (1.0 - e + e / (1.0 + bs * bs))
    return p.tyre_mu * fz_n * math.cos(c * math.atan(phi)) * c * dphi / (1.0 + phi * phi)


def _solve(jt: float, rt: float, dd: float, td0: float, st: PlantState, c: StepConstants,
           ft0: float, aw: float, av: float, fres: float) -> tuple[float, float, float]:
    """Backward/midpoint step of (transmission, wheel, vehicle): the 3x3 tridiagonal system

        (jt/h + bt + dd) dwt - dd dww                  = rt - bt wt - td0 - dd wrel
        -dd dwt + (jw/h + dd + rw aw) dww + rw av dv   = td0 + dd wrel - rw ft0
                  -aw dww + (m/h - av) dv              = ft0 - fres

    solved in closed form (Thomas algorithm). Returns the speed changes.
    """
    h = c.step_s
    rw = c.wheel_radius_m
    bt = c.transmission_damping_nms_rad
    wrel = st.omega_t_rad_s - st.omega_w_rad_s
    a11 = jt / h + bt + dd
    a12 = -dd
    b1 = rt - bt * st.omega_t_rad_s - td0 - dd * wrel
    a21 = -dd
    a22 = c.wheel_inertia / h + dd + rw * aw
    a23 = rw * av
    b2 = td0 + dd * wrel - rw * ft0
    a32 = -aw
    a33 = c.mass_kg / h - av
    b3 = ft0 - fres
    # forward elimination
    m2 = a21 / a11
    a22p = a22 - m2 * a12
    b2p = b2 - m2 * b1
    m3 = a32 / a22p
    a33p = a33 - m3 * a23
    b3p = b3 - m3 * b2p
    dv = b3p / a33p
    dww = (b2p - a23 * dv) / a22p
    dwt = (b1 - a12 * dww) / a11
    return dwt, dww, dv


class _Tyre(NamedTuple):
    """The tyre force linearised about the step's start (backward Euler on the force)."""

    slip: float  # S at the step's start
    force_n: float  # Ft there
    per_wheel_speed: float  # dFt/d(omega_w), N s/rad, with the slip's denominator held
    per_vehicle_speed: float  # dFt/dv, N s/m


def _actuator_force_n(force_n: float, cmd_n: float, c: StepConstants) -> float:
    """Exact first-order lag towards the command, then rate and range limits."""
    full = c.clamp_force_max_n
    cmd = min(max(cmd_n, 0.0), full)
    dfn = (cmd - force_n) * c.lag_factor
    dfn = min(max(dfn, -c.rate_step_n), c.rate_step_n)
    return min(max(force_n + dfn, 0.0), full)


def _engine_torque_nm(omega_e_rad_s: float, demand_nm: float, c: StepConstants) -> float:
    """Fuel cut above the rev limit (drag only)."""
    if omega_e_rad_s > c.engine_rev_limit_rad_s and demand_nm > c.engine_drag_torque_nm:
        return c.engine_drag_torque_nm
    return demand_nm


def _shaft_contact(st: PlantState, c: StepConstants) -> tuple[int, float, float]:
    """Contact (+1 drive, -1 coast, 0 in the gap) decided on the predicted mid-step twist
    (dead zone, Eq. 11), and the shaft torque's damping term and start value in contact."""
    h = c.step_s
    alpha = c.alpha_rad
    wrel0 = st.omega_t_rad_s - st.omega_w_rad_s
    phi = st.shaft_twist_rad
    phi_mid_pred = phi + 0.5 * h * wrel0
    if phi_mid_pred > alpha:
        contact = 1
    elif phi_mid_pred < -alpha:
        contact = -1
    else:
        return 0, 0.0, 0.0
    # spring at the midpoint twist: ks*(phi + h/4*(wrel0 + wrel1) -+ alpha) + cs*wrel1
    ks = c.shaft_stiffness_nm_rad
    dd = ks * h * 0.25 + c.shaft_damping_nms_rad
    return contact, dd, ks * (phi + 0.25 * h * wrel0 - contact * alpha)


def _tyre(st: PlantState, c: StepConstants) -> _Tyre:
    rw = c.wheel_radius_m
    fz = c.fz_n
    vw = rw * st.omega_w_rad_s
    v = st.v_m_s
    den = max(abs(vw), abs(v), c.tyre_slip_speed_floor_m_s)
    slip_s = (vw - v) / den
    dft_ds = _magic_formula_slope(slip_s, fz, c)
    # dS/dvw and dS/dv with the denominator held (exact when den is the floor, near-exact else)
    return _Tyre(slip_s, magic_formula_force_n(slip_s, fz, c), dft_ds * rw / den, -dft_ds / den)


def _resistance_n(v_m_s: float, grade_rad: float, c: StepConstants) -> float:
    """Aero, rolling and grade forces, explicit (slow and smooth)."""
    rolling = c.rolling_n * math.tanh(v_m_s / c.rolling_speed_smoothing_m_s)
    return (c.aero_k * v_m_s * abs(v_m_s) + rolling +
            c.mass_kg * c.gravity_m_s2 * math.sin(grade_rad))


class _Bodies(NamedTuple):
    """The step of transmission, wheels and vehicle, and the torques it took."""

    dwt: float  # transmission speed change, rad/s
    dww: float  # wheel speed change, rad/s
    dv: float  # vehicle speed change, m/s
    tc: float  # clutch torque, N m
    td: float  # shaft torque, N m
    contact: int  # the shaft's contact after the step (0 if it had to open)
    locked: bool  # the clutch stayed locked (before the slip's sign test)
    slip_dir: int


def _bodies(st: PlantState, c: StepConstants, tf: float, fn: float, shaft: tuple[int, float,
            float], ty: _Tyre, fres: float) -> _Bodies:
    """The clutch locked (one body with the engine, unlocking if the torque it must carry
    exceeds its static capacity) or slipping (Stribeck torque), the shaft reopened if the
    damper would pull the flanks apart."""
    h = c.step_s
    n = c.ratio
    contact, dd, td0 = shaft
    ft0, aw, av = ty.force_n, ty.per_wheel_speed, ty.per_vehicle_speed
    locked = st.locked
    slip_dir = st.slip_dir
    capacity_static = c.mu_scale * c.mu_stick * fn * c.clutch_radius_m
    tc = 0.0
    if locked:
        dwt, dww, dv = _solve(c.locked_inertia, n * tf, dd, td0, st, c, ft0, aw, av, fres)
        tc_req = tf - c.flywheel_inertia_kg_m2 * n * dwt / h
        if abs(tc_req) > capacity_static:
            locked = False
            slip_dir = 1 if tc_req > 0.0 else -1
        else:
            tc = tc_req
    if not locked:
        slip0 = st.omega_e_rad_s - n * st.omega_t_rad_s
        mu = stribeck_mu(slip0, c, c.mu_scale)
        tc = slip_dir * mu * fn * c.clutch_radius_m
        dwt, dww, dv = _solve(c.transmission_inertia_kg_m2, n * tc, dd, td0, st, c,
                              ft0, aw, av, fres)
    if not contact:
        return _Bodies(dwt, dww, dv, tc, 0.0, 0, locked, slip_dir)
    td = td0 + dd * ((st.omega_t_rad_s + dwt) - (st.omega_w_rad_s + dww))
    if td * contact >= 0.0:
        return _Bodies(dwt, dww, dv, tc, td, contact, locked, slip_dir)
    # the damper would pull the flanks apart: shaft open this step
    if locked:
        dwt, dww, dv = _solve(c.locked_inertia, n * tf, 0.0, 0.0, st, c,
                              ft0, aw, av, fres)
        tc = tf - c.flywheel_inertia_kg_m2 * n * dwt / h
    else:
        dwt, dww, dv = _solve(c.transmission_inertia_kg_m2, n * tc, 0.0, 0.0, st, c,
                              ft0, aw, av, fres)
    return _Bodies(dwt, dww, dv, tc, 0.0, 0, locked, slip_dir)


def step(st: PlantState, u: PlantInputs, model: PlantModel) -> tuple[PlantState, Truth]:
    """Advance the plant by ``model.step_s`` seconds."""
    return step_flat(st, u, model.constants)


def step_flat(st: PlantState, u: PlantInputs, c: StepConstants) -> tuple[PlantState, Truth]:
    """:func:`step` on the flat constants: the function :mod:`plant.compiled` compiles."""
    h = c.step_s
    n = c.ratio
    rw = c.wheel_radius_m
    fn = _actuator_force_n(st.clamp_force_n, u.clamp_force_cmd_n, c)
    tf = _engine_torque_nm(st.omega_e_rad_s, u.engine_torque_nm, c)
    ty = _tyre(st, c)
    b = _bodies(st, c, tf, fn, _shaft_contact(st, c), ty,
                _resistance_n(st.v_m_s, u.grade_rad, c))
    tc, locked = b.tc, b.locked
    wt1 = st.omega_t_rad_s + b.dwt
    ww1 = st.omega_w_rad_s + b.dww
    v = st.v_m_s
    v1 = v + b.dv
    if locked:
        we1 = n * wt1
    else:
        we1 = st.omega_e_rad_s + h * (tf - tc) / c.flywheel_inertia_kg_m2
        slip1 = we1 - n * wt1
        if slip1 * b.slip_dir <= 0.0:
            # Slip changed sign within the step: lock, merging the two bodies' momentum.
            jf = c.flywheel_inertia_kg_m2
            jt = c.transmission_inertia_kg_m2
            wt1 = (jf * n * we1 + jt * wt1) / (jf * n * n + jt)
            we1 = n * wt1
            locked = True
    wrel0 = st.omega_t_rad_s - st.omega_w_rad_s
    slip_end = we1 - n * wt1
    ft = ty.force_n + ty.per_wheel_speed * b.dww + ty.per_vehicle_speed * b.dv
    slip_mid = 0.5 * ((st.omega_e_rad_s - n * st.omega_t_rad_s) + slip_end)
    new = PlantState(
        t_s=st.t_s + h, omega_e_rad_s=we1, omega_t_rad_s=wt1,
        shaft_twist_rad=st.shaft_twist_rad + 0.5 * h * (wrel0 + (wt1 - ww1)),
        omega_w_rad_s=ww1, v_m_s=v1, clamp_force_n=fn, locked=locked, slip_dir=b.slip_dir,
        distance_m=st.distance_m + 0.5 * h * (v + v1))
    truth = Truth(
        engine_torque_nm=tf, clutch_torque_nm=tc, shaft_torque_nm=b.td, tyre_force_n=ft,
        accel_m_s2=b.dv / h, slip_rad_s=slip_end, tyre_slip=ty.slip,
        backlash_contact=b.contact,
        clutch_loss_w=0.0 if locked and st.locked else abs(tc * slip_mid),
        tyre_loss_w=ft * (rw * ww1 - v1))
    return new, truth
