"""Study: how much the benchmark's hump depends on the length of the locked tail it is read
against, over the whole robustness matrix.

    python bench/bench_hump_tail.py [--long 3.7] [--param law=paper]

Every case runs once to ``--long`` seconds (default :data:`hil.studies.hump_floor.LONG_RUN_S`).
Its KPIs are read twice from that one run: on its first 3 s (the matrix's run: the same
trace, the loop is causal) and on the whole of it, and the matrix's limits are applied to
each. The hump is measured against the line fitted to the locked tail from relock + 0.2 s;
a 3 s run leaves a relock after 1.8 s less than the 0.5 s that needs, and the run's final
value (its last 0.5 s, which still holds the closing) stands in. Prints the misses under each
reading and every case whose hump moves by more than ``--show`` points.
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from hil.analysis.kpi import compute_kpis
from hil.params import build_calibration, parse_params, scenario_with
from hil.rig.mil import run
from hil.studies import robust
from hil.studies.hump_floor import LONG_RUN_S


def _kpis(series: dict[str, np.ndarray], event_s: float, end_s: float) -> dict:
    keep = np.asarray(series["t_s"]) <= end_s + 1e-9
    slip = np.asarray(series["slip_rad_s"])[keep]
    return compute_kpis(np.asarray(series["t_s"])[keep],
                        np.asarray(series["accel_m_s2"])[keep], event_s, slip_rad_s=slip,
                        clutch_loss_w=np.asarray(series["clutch_loss_w"])[keep],
                        locked=slip == 0.0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--long", type=float, default=LONG_RUN_S, help="the longer run (s)")
    ap.add_argument("--show", type=float, default=1.0, help="list humps moving more (points)")
    ap.add_argument("--param", action="append", default=[])
    args = ap.parse_args()
    cal = build_calibration(parse_params(args.param)[2])
    short, longer = [], []
    for case in robust.cases():
        scen, model, _ = parse_params(case.params())
        scenario = scenario_with(robust.SCENARIOS[case.scenario][0],
                                 {**scen, "duration_s": args.long})
        series = run(scenario, cal, **model).series
        short.append((case, _kpis(series, scenario.event_s, robust.DURATION_S)))
        longer.append((case, _kpis(series, scenario.event_s, args.long)))
    for name, results in ((f"{robust.DURATION_S:g} s", short), (f"{args.long:g} s", longer)):
        misses = robust.violations(results)
        kinds = collections.Counter(lim.kpi for lim, _, _ in misses)
        print(f"read on {name}: {len(misses)} misses {dict(kinds)}")
    print(f"\ncase                    relock s  hump % on {robust.DURATION_S:g} s  "
          f"on {args.long:g} s")
    for (case, a), (_, b) in zip(short, longer, strict=True):
        if abs(a["hump_pct"] - b["hump_pct"]) > args.show:
            relock = "never" if a["relock_s"] is None else f"{a['relock_s']:.2f}"
            print(f"{case.label:24s} {relock:>8}  {a['hump_pct']:14.2f}  {b['hump_pct']:8.2f}")


if __name__ == "__main__":
    main()
