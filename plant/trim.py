"""Initial conditions trimmed to the quasi-steady state of a given operating point.

"Steady" for a car on a constant engine torque means every body accelerates together: the
clutch locked, the shaft wound up (on the drive or coast flank) by exactly the torque that
accelerates the wheels and the car, the tyre at exactly the slip that makes that force. A run
trimmed this way starts with zero shuffle, so no 6 s of pre-roll are needed (the paper's runs
start at t = 6 s for that reason).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial

from plant.physics import PlantModel, PlantState, magic_formula_force_n

__all__ = ["trimmed_state"]


def _force_balance_n(slip: float, *, model: PlantModel, target_n: float) -> float:
    """Tyre force at ``slip`` minus the force the steady state needs (N)."""
    return magic_formula_force_n(slip, model.fz_n, model.params) - target_n


def _root(f: Callable[[float], float], lo: float, hi: float) -> float:
    """A root of ``f`` in [lo, hi] (a sign change) by bisection to the last bit. Not scipy's
    brentq: importing scipy.optimize was 270 ms of a plant node's 450 ms start-up."""
    f_lo = f(lo)
    if f_lo * f(hi) > 0.0:
        raise ValueError(f"no sign change of the tyre force balance in [{lo}, {hi}]")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        f_mid = f(mid)
        if f_mid == 0.0:
            return mid
        if (f_mid < 0.0) == (f_lo < 0.0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def trimmed_state(model: PlantModel, engine_speed_rpm: float, engine_torque_nm: float,
                  grade_rad: float = 0.0) -> PlantState:
    """State at engine speed ``engine_speed_rpm`` on constant ``engine_torque_nm``."""
    p = model.params
    if engine_speed_rpm <= 0.0:
        raise ValueError(f"engine speed {engine_speed_rpm} rpm: expected > 0")
    n = model.ratio
    rw = p.wheel_radius_m
    omega_e = engine_speed_rpm * math.pi / 30.0
    omega_w = omega_e / n
    slip = 0.0
    v = rw * omega_w
    for _ in range(4):  # fixed point: slip depends on force, speed on slip (converges fast)
        rolling = model.rolling_n * math.tanh(v / p.rolling_speed_smoothing_m_s)
        fres = (model.aero_k * v * abs(v) + rolling
                + p.mass_kg * p.gravity_m_s2 * math.sin(grade_rad))
        j_total = model.locked_inertia + model.wheel_inertia + p.mass_kg * rw * rw
        alpha_w = (n * engine_torque_nm - p.transmission_damping_nms_rad * omega_w
                   - rw * fres) / j_total
        ft = p.mass_kg * rw * alpha_w + fres
        slip = _root(partial(_force_balance_n, model=model, target_n=ft), -0.15, 0.15)
        v = rw * omega_w * (1.0 - slip) if slip >= 0 else rw * omega_w / (1.0 + slip)
    td = model.wheel_inertia * alpha_w + rw * ft
    contact = 1.0 if td >= 0.0 else -1.0
    twist = contact * model.alpha_rad + td / p.shaft_stiffness_nm_rad
    return PlantState(t_s=0.0, omega_e_rad_s=omega_e, omega_t_rad_s=omega_w, shaft_twist_rad=twist,
                      omega_w_rad_s=omega_w, v_m_s=v, clamp_force_n=p.clamp_force_max_n,
                      locked=True)
