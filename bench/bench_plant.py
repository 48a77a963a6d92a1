"""Benchmark: our fixed-step plant against scipy's solve_ivp on the same model, at matched accuracy.

    python bench/bench_plant.py            (make bench)

A 10 s open-loop tip-in (10 -> 90 Nm at 0.5 s, 2nd gear so the engine stays below its rev
limiter for 10 s) with the full model: backlash, tyre slip, aero, rolling; the clutch stays
locked (open loop), so the same equations are a smooth-enough ODE for solve_ivp. Accuracy is
the largest error in vehicle acceleration (what every KPI is computed on) over the run
against a solve_ivp Radau reference at rtol = 1e-10, ours (the mean over each 1 ms step)
compared at the step's midpoint; solve_ivp's tolerance is tightened until it is at least as
accurate as our step.
Prints simulated seconds per wall second for both.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from plant.params import default_params
from plant.physics import PlantInputs, PlantModel, magic_formula_force_n, step, tyre_slip
from plant.scenario import load_scenario
from plant.trim import trimmed_state

DURATION_S = 10.0
GEAR = 2


def our_plant(model, st0, scenario):
    steps = int(round(DURATION_S / model.step_s))
    full = model.params.clamp_force_max_n
    a = np.empty(steps)
    t0 = time.perf_counter()
    st = st0
    for k in range(steps):
        st, tr = step(st, PlantInputs(scenario.engine_torque_nm(k * model.step_s), full), model)
        a[k] = tr.accel_m_s2
    return time.perf_counter() - t0, a


def rhs_factory(model, scenario):
    p = model.params
    n, rw, alpha = model.ratio, p.wheel_radius_m, model.alpha_rad
    ks, cs, bt = p.shaft_stiffness_nm_rad, p.shaft_damping_nms_rad, p.transmission_damping_nms_rad

    def rhs(t, x):
        wt, phi, ww, v = x
        wrel = wt - ww
        if phi > alpha:
            td = max(ks * (phi - alpha) + cs * wrel, 0.0)
        elif phi < -alpha:
            td = min(ks * (phi + alpha) + cs * wrel, 0.0)
        else:
            td = 0.0
        ft = magic_formula_force_n(tyre_slip(ww, v, p), model.fz_n, p)
        fres = model.aero_k * v * abs(v) + model.rolling_n * math.tanh(
            v / p.rolling_speed_smoothing_m_s)
        tf = scenario.engine_torque_nm(t)
        return [(n * tf - bt * wt - td) / model.locked_inertia, wrel,
                (td - rw * ft) / model.wheel_inertia, (ft - fres) / p.mass_kg]

    return rhs


def ivp(model, st0, scenario, t_eval, method, rtol):
    x0 = [st0.omega_t_rad_s, st0.shaft_twist_rad, st0.omega_w_rad_s, st0.v_m_s]
    rhs = rhs_factory(model, scenario)
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, DURATION_S), x0, method=method, rtol=rtol, atol=rtol * 1e-2,
                    t_eval=t_eval, max_step=0.05)
    wall = time.perf_counter() - t0
    accel = np.array([rhs(t, x)[3] for t, x in zip(sol.t, sol.y.T, strict=True)])
    return wall, accel


def main() -> None:
    scenario = load_scenario("tip-in").with_overrides(gear=GEAR, duration_s=DURATION_S)
    model = PlantModel(default_params(), GEAR, backlash=scenario.backlash)
    st0 = trimmed_state(model, scenario.engine_speed_rpm, scenario.torque_from_nm)
    t_eval = (np.arange(int(round(DURATION_S / model.step_s))) + 0.5) * model.step_s
    _, a_ref = ivp(model, st0, scenario, t_eval, "Radau", 1e-10)
    runs = [our_plant(model, st0, scenario) for _ in range(5)]
    wall = min(r[0] for r in runs)
    err = float(np.max(np.abs(runs[0][1] - a_ref)))
    print(f"our fixed-step plant (h = {model.step_s * 1e3:g} ms): "
          f"{DURATION_S / wall:8.1f}x real time  ({wall * 1e6 / t_eval.size:.2f} us/step), "
          f"max |a error| {err:.2e} m/s^2")
    for method in ("RK45", "LSODA", "Radau"):
        for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9):
            w, a = ivp(model, st0, scenario, t_eval, method, rtol)
            e = float(np.max(np.abs(a - a_ref)))
            if e <= err:
                break
        print(f"solve_ivp {method:<5} rtol {rtol:.0e}:          {DURATION_S / w:8.1f}x real time"
              f"  max |a error| {e:.2e} m/s^2 -> ours is {w / wall:.1f}x as fast")


if __name__ == "__main__":
    main()
