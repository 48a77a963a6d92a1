"""Study: what the first-peak, hump and relock targets leave for closing the slip, and how
the hump KPI reads a late closing, on every nominal tip-in of the robustness matrix.

    python bench/bench_momentum_budget.py [--param law=paper]

The slip's angular momentum If x w_max (w_max the largest slip after the event) is spent as
clutch torque above the locked torque before the clutch relocks. With at most 3 % of the
clutch torque step dT above it until 0.5 s (the first-peak target) and 5 % from then to
1.5 s (hump and relock), at most dT x (0.03 x (0.5 - t_max) + 0.05 x 1.0) N m s is spent: a
ratio If x w_max / budget above 1 means the three targets cannot all be met with that slip
(an estimate: the torque's share is taken as the acceleration's; inf: the slip peaks after
1.5 s).

``floor %``: the least hump a closing could give that spends the momentum left after the
first-peak window (3 % until 0.5 s) as a constant excess from then to 1.5 s: a hump target
below it cannot be met with a 1.5 s relock (the same estimate as the ratio).

The hump columns: ``hump_pct`` as the benchmark reports it (matrix v3: against the line
fitted to the locked tail, from relock + 0.2 s to the end; the run's final value where that
tail is under 0.5 s), as matrix v2 read it (against the line fitted to the run's second
half, which takes a late closing's end into the trend), and against the run's final value
(an upper bound).
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from hil.analysis.kpi import compute_kpis, trace_kpis
from hil.params import build_calibration, parse_params, scenario_with
from hil.rig.mil import run
from hil.studies import robust

_NOMINAL = {lim.kpi: lim.nominal if lim.nominal is not None else lim.worst
            for lim in robust.LIMITS if not lim.scenarios}  # the targets every tip-in has
FIRST_PEAK_SHARE = _NOMINAL["shunt_pct"] / 100.0
HUMP_SHARE = _NOMINAL["hump_pct"] / 100.0
RELOCK_S = _NOMINAL["relock_s"]
FIRST_PEAK_END_S = 0.5  # the first-peak window (hil.analysis.kpi)


def budget(trace: Any, kpis: dict[str, Any], flywheel_kg_m2: float) -> dict[str, float]:
    """The momentum to spend, the budget the targets leave, and the humps (see above)."""
    t = np.asarray(trace["t_s"]) - trace.scenario.event_s
    a = np.asarray(trace["accel_m_s2"])
    slip = np.abs(np.asarray(trace["slip_rad_s"]))
    tc = np.asarray(trace["clutch_torque_nm"])
    after = t > 0.0
    k = int(np.argmax(np.where(after, slip, 0.0)))
    step_nm = float(tc[t > t[-1] - 0.5].mean() - tc[(t > -0.1) & (t <= 0.0)].mean())
    t_max = float(t[k])
    allowed = max(0.0, step_nm * (FIRST_PEAK_SHARE * max(0.0, FIRST_PEAK_END_S - t_max)
                                  + HUMP_SHARE * (RELOCK_S - max(FIRST_PEAK_END_S, t_max))))
    need = flywheel_kg_m2 * float(slip[k])
    window_s = RELOCK_S - max(FIRST_PEAK_END_S, t_max)
    first_peak_nm_s = step_nm * FIRST_PEAK_SHARE * max(0.0, FIRST_PEAK_END_S - t_max)
    floor = (100.0 * max(0.0, need - first_peak_nm_s) / (step_nm * window_s)
             if window_s > 0.0 else float("inf"))
    relock = kpis["relock_s"] if kpis["relock_s"] is not None else float(t[-1])
    late = after & (t > FIRST_PEAK_END_S)
    step = kpis["a_final_m_s2"] - kpis["a_initial_m_s2"]
    v2 = compute_kpis(trace["t_s"], a, trace.scenario.event_s)["hump_pct"]  # no clutch state
    return {"step_nm": step_nm, "slip_max": float(slip[k]), "t_max": t_max, "need": need,
            "budget": allowed, "floor": floor,
            "ratio": need / allowed if allowed > 0.0 else float("inf"),
            "relock": relock, "hump": kpis["hump_pct"], "hump_v2": v2,
            "hump_final": 100.0 * float(np.max(a[late] - kpis["a_final_m_s2"])) / step}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--param", action="append", default=[])
    args = ap.parse_args()
    cal = build_calibration(parse_params(args.param)[2])
    flywheel = float(cal.vehicle["flywheel_inertia_kg_m2"])
    print("case              dT N m  w_max rad/s   If*w  budget N m s  ratio  relock s"
          "  floor %   hump %  v2's hump %  final %")
    for case in robust.cases([s for s in robust.SCENARIOS if s != "S3"], None, ["nominal"]):
        scen, model, _ = parse_params(case.params())
        trace = run(scenario_with(robust.SCENARIOS[case.scenario][0], scen), cal, **model)
        b = budget(trace, trace_kpis(trace), flywheel)
        print(f"{case.label:16s} {b['step_nm']:7.1f}  {b['slip_max']:5.1f} at {b['t_max']:.2f}"
              f"  {b['need']:5.2f}  {b['budget']:12.2f}  {b['ratio']:5.2f}  {b['relock']:8.2f}"
              f"  {b['floor']:7.2f}  {b['hump']:7.2f}  {b['hump_v2']:11.2f}"
              f"  {b['hump_final']:7.2f}")


if __name__ == "__main__":
    main()
