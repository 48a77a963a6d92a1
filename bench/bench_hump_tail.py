"""Study: why the benchmark reads the hump against the rigid car (matrix v4), over the whole
robustness matrix.

    python bench/bench_hump_tail.py [--long 3.7] [--show 1.0] [--param law=paper]

Every case runs once to ``--long`` seconds; its KPIs are read from that one run on its first
3 s (the matrix's run: the loop is causal, so the same trace) and on the whole of it, each
way the hump can be read: against the line fitted to the locked tail (matrix v3: from
relock + 0.2 s, or the run's final value where that tail is under 0.5 s) and against the
rigid car's acceleration (:mod:`plant.quasi_static`, matrix v4). Prints the misses under
each reading and every case whose fitted hump moves by more than ``--show`` points with the
run's length. The default 3.7 s leaves a 0.5 s locked tail after a relock at the 2.5 s
worst-case target and stays short of the fuel cut a light car reaches in 1st gear.
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from hil.analysis.kpi import compute_kpis
from hil.params import build_calibration, parse_params, scenario_with
from hil.rig.mil import run
from hil.studies import robust
from plant.quasi_static import RIGID_ACCEL


def _kpis(series: dict[str, np.ndarray], event_s: float, end_s: float, rigid: bool) -> dict:
    keep = np.asarray(series["t_s"]) <= end_s + 1e-9
    slip = np.asarray(series["slip_rad_s"])[keep]
    return compute_kpis(np.asarray(series["t_s"])[keep],
                        np.asarray(series["accel_m_s2"])[keep], event_s, slip_rad_s=slip,
                        clutch_loss_w=np.asarray(series["clutch_loss_w"])[keep],
                        locked=slip == 0.0,
                        accel_rigid_m_s2=series[RIGID_ACCEL][keep] if rigid else None)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--long", type=float, default=3.7, help="the longer run (s)")
    ap.add_argument("--show", type=float, default=1.0, help="list humps moving more (points)")
    ap.add_argument("--param", action="append", default=[])
    args = ap.parse_args()
    cal = build_calibration(parse_params(args.param)[2])
    short = f"{robust.DURATION_S:g} s"
    longer = f"{args.long:g} s"
    readings: dict[tuple[str, str], list] = collections.defaultdict(list)
    for case in robust.cases():
        scen, model, _ = parse_params(case.params())
        scenario = scenario_with(robust.SCENARIOS[case.scenario][0],
                                 {**scen, "duration_s": args.long})
        series = run(scenario, cal, **model).series
        for end, name in ((robust.DURATION_S, short), (args.long, longer)):
            for rigid, how in ((False, "line"), (True, "rigid car")):
                readings[(how, name)].append(
                    (case, _kpis(series, scenario.event_s, end, rigid)))
    for (how, name), results in readings.items():
        misses = robust.violations(results)
        kinds = dict(collections.Counter(lim.kpi for lim, _, _ in misses))
        print(f"hump against the {how:9s} on {name}: {len(misses)} misses {kinds}")
    print(f"\ncase                    relock s   against the line on {short} / {longer}"
          f"   against the rigid car on {short} / {longer}")
    rows = zip(readings[("line", short)], readings[("line", longer)],
               readings[("rigid car", short)], readings[("rigid car", longer)], strict=True)
    for (case, a), (_, b), (_, c), (_, d) in rows:
        if abs(a["hump_pct"] - b["hump_pct"]) > args.show:
            relock = "never" if a["relock_s"] is None else f"{a['relock_s']:.2f}"
            print(f"{case.label:24s} {relock:>8}   {a['hump_pct']:21.2f} / {b['hump_pct']:5.2f}"
                  f"   {c['hump_pct']:26.2f} / {d['hump_pct']:5.2f}")


if __name__ == "__main__":
    main()
