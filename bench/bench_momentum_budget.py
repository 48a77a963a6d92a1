"""Study: what the hump and relock targets leave for closing the slip, and how
the hump KPI reads a late closing, on every nominal tip-in of the robustness matrix.

    python bench/bench_momentum_budget.py [--param law=paper]

The momentum, the budget, their ratio and the floor: :mod:`hil.studies.hump_floor` (a ratio
above 1: a 5 % hump and a 1.5 s relock cannot both be met with that slip;
the floor: the least hump a closing of it could give with the relock in time).

The hump columns: ``hump_pct`` as the benchmark reports it (matrix v3: against the line
fitted to the locked tail, from relock + 0.2 s to the end; the run's final value where that
tail is under 0.5 s), as matrix v2 read it (against the line fitted to the run's second
half, which takes a late closing's end into the trend), and against the run's final value
(an upper bound).
"""

from __future__ import annotations

import argparse

import numpy as np

from hil.analysis.kpi import TIP_IN_WINDOW_S, compute_kpis, trace_kpis
from hil.params import build_calibration, parse_params, scenario_with
from hil.rig.mil import run
from hil.studies import robust
from hil.studies.hump_floor import budget, car_side_kg_m2


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--param", action="append", default=[])
    args = ap.parse_args()
    cal = build_calibration(parse_params(args.param)[2])
    flywheel = float(cal.vehicle["flywheel_inertia_kg_m2"])
    print("case              dT N m  w_max rad/s    J*w  budget N m s  ratio  relock s"
          "  floor %   hump %  v2's hump %  final %")
    for case in robust.cases([s for s in robust.SCENARIOS if s != "S3"], None, ["nominal"]):
        scen, model, _ = parse_params(case.params())
        trace = run(scenario_with(robust.SCENARIOS[case.scenario][0], scen), cal, **model)
        kpis = trace_kpis(trace)
        b = budget(trace, flywheel, car_side_kg_m2(cal.vehicle, case.gear))
        t = np.asarray(trace["t_s"]) - trace.scenario.event_s
        a = np.asarray(trace["accel_m_s2"])
        late = t > TIP_IN_WINDOW_S  # after a tip-in's first-peak window
        step = kpis["a_final_m_s2"] - kpis["a_initial_m_s2"]
        final = 100.0 * float(np.max(a[late] - kpis["a_final_m_s2"])) / step
        v2 = compute_kpis(trace["t_s"], a, trace.scenario.event_s)["hump_pct"]  # no clutch state
        relock = kpis["relock_s"] if kpis["relock_s"] is not None else float(t[-1])
        print(f"{case.label:16s} {b['step_nm']:7.1f}  {b['slip_max_rad_s']:5.1f} at "
              f"{b['t_max_s']:.2f}  {b['need_nm_s']:5.2f}  {b['budget_nm_s']:12.2f}  "
              f"{b['ratio']:5.2f}  {relock:8.2f}  {b['floor_pct']:7.2f}  "
              f"{kpis['hump_pct']:7.2f}  {v2:11.2f}  {final:7.2f}")


if __name__ == "__main__":
    main()
