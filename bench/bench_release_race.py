"""Why the ECU's slow-actuator tip-outs miss: the release oracle (hil/studies/release_bound.py)
given the ECU's handicaps one at a time -- its detection delay and its idle clamp -- beside
the ECU's own first peak. Prints one table; run on demand:

    python bench/bench_release_race.py [--gears 1 2 3]

The ECU's idle clamp is measured from its run (the clamp at the event over the capacity the
engine torque needs at the true friction); its detection delay from the first period that
reports TIP_OUT after the pedal moved.
"""

from __future__ import annotations

import argparse

from hil.analysis.kpi import trace_kpis
from hil.params import build_calibration, parse_params, scenario_with
from hil.rig.mil import run
from hil.studies.release_bound import ecu_handicaps, oracle_tip_out
from hil.studies.robust import SCENARIOS, RobustCase

CAL = build_calibration({})


def _ecu_shunt_pct(case: RobustCase) -> float:
    """The shipped calibration's first peak in ``case`` (its in-process run)."""
    scen, model, _ = parse_params(case.params())
    return float(trace_kpis(run(scenario_with(SCENARIOS[case.scenario][0], scen), CAL,
                                **model))["shunt_pct"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--gears", type=int, nargs="+", default=[1, 2, 3])
    args = ap.parse_args()
    print("first peak %, S3: the oracle (2 % idle margin, no delay), with the ECU's detection "
          "delay, with its idle clamp, with both; the ECU")
    for perturbation in ("lag-50ms", "lag-100ms"):
        for gear in args.gears:
            case = RobustCase("S3", gear, perturbation)
            ecu = _ecu_shunt_pct(case)
            detect, factor = ecu_handicaps(case, CAL)
            cells = [oracle_tip_out(case, detect_s=d, idle_factor=f).shunt_pct
                     for d, f in ((0.0, None), (detect, None), (0.0, factor), (detect, factor))]
            print(f"{case.label:18s} oracle {cells[0]:5.1f} | +{detect * 1e3:.0f} ms "
                  f"{cells[1]:5.1f} | idle x{factor:.2f} {cells[2]:5.1f} | both {cells[3]:5.1f}"
                  f" | ECU {ecu:5.1f}")


if __name__ == "__main__":
    main()
