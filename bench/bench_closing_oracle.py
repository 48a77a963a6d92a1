"""The nominal tip-ins' three targets against the closing oracle (hil/studies/closing_oracle.py):
what a controller that knows the plant and has no delay trades between the first-peak shunt,
the hump and the relock, beside the shipped ECU. Prints one table; run on demand (about 15 s
a case):

    python bench/bench_closing_oracle.py [--cases T50/g1/nominal S1/g1/nominal ...]
"""

from __future__ import annotations

import argparse
import itertools

from hil.analysis.kpi import trace_kpis
from hil.params import build_calibration, parse_params, scenario_with
from hil.rig.mil import run
from hil.studies import robust
from hil.studies.closing_oracle import Strategy, best_point, sweep

DROPS = (0.64, 0.8)  # of the carried torque; the ECU's ff_start is 0.64
RISES_NM_S = (150.0, 300.0, 450.0, 900.0)  # the ECU's 75 ms ramp is about 530
EXCESSES_NM = (1.2, 1.5, 1.8, 2.1, 2.4, 2.7, 3.0, 3.5, 4.0, 5.0, 6.0)  # 5 % of T130: 5.7
HOLDS_S = (0.15, 0.25, 0.35)  # the ECU's control phase ends 0.2 s after detection
EXCESS_IN_S = (0.15, 0.3)  # the ECU's planned rise: 0.25 s
GRID = [Strategy(*x) for x in itertools.product(DROPS, RISES_NM_S, EXCESSES_NM, HOLDS_S,
                                                 EXCESS_IN_S)]
_TARGETS = {lim.kpi: lim.nominal if lim.nominal is not None else lim.worst
            for lim in robust.LIMITS if not lim.scenarios}


def _fmt(point: object) -> str:
    if point is None:
        return "none"
    s = point.strategy
    return (f"{point.shunt_pct:.2f} / {point.hump_pct:.2f} / {point.relock_s:.2f} "
            f"(D {s.drop:.2f}, R {s.rise_nm_s:.0f}, E {s.excess_nm:.1f}, hold {s.hold_s:.2f}, "
            f"in {s.excess_in_s:.2f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", nargs="*", default=[
        c.label for c in robust.cases() if c.perturbation == "nominal"
        and c.scenario != "S3"])
    args = parser.parse_args()
    cal = build_calibration({})
    by_label = {c.label: c for c in robust.cases()}
    shunt, hump, relock = (_TARGETS[k] for k in ("shunt_pct", "hump_pct", "relock_s"))
    print(f"targets: shunt <= {shunt} %, hump <= {hump} %, relock <= {relock} s; the oracle "
          f"drops to D {DROPS} x the carried torque, rises at R {RISES_NM_S} N m/s to the "
          f"locked torque, and from hold {HOLDS_S} s ramps in over {EXCESS_IN_S} s an "
          f"excess E {EXCESSES_NM} N m ({len(GRID)} strategies)")
    print("case | ECU shunt / hump / relock | oracle: least hump, shunt and relock met | "
          "oracle meets all three")
    for label in args.cases:
        case = by_label[label]
        scen, model, _ = parse_params(case.params())
        k = trace_kpis(run(scenario_with(robust.SCENARIOS[case.scenario][0], scen), cal,
                           **model))
        best = best_point(sweep(case, GRID), shunt, hump, relock)
        print(f"{label} | {k['shunt_pct']:.2f} / {k['hump_pct']:.2f} / {k['relock_s']:.2f} | "
              f"{_fmt(best['least_hump'])} | "
              f"{'yes' if best['all_targets'] else 'no'}", flush=True)


if __name__ == "__main__":
    main()
