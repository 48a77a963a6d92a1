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

import numpy as np

from ecu.modes import TIP_OUT
from hil.analysis.kpi import trace_kpis
from hil.params import build_calibration, parse_params, scenario_with
from hil.rig.mil import run
from hil.studies.release_bound import oracle_tip_out
from hil.studies.robust import SCENARIOS, RobustCase
from plant.params import default_params


def _ecu(case: RobustCase) -> tuple[float, float, float]:
    """The ECU's first peak %, its idle clamp over the engine torque's capacity, and its
    detection delay (s), from the shipped calibration's in-process run."""
    scen, model, _ = parse_params(case.params())
    scenario = scenario_with(SCENARIOS[case.scenario][0], scen)
    tr = run(scenario, build_calibration({}), **model)
    p = default_params()
    per_nm = 1.0 / (p.mu_stick * model.get("mu_scale", 1.0) * p.clutch_radius_m)
    t = tr["t_s"]
    k = int(np.searchsorted(t, scenario.event_s))
    factor = float(tr["clamp_force_n"][k] / (abs(tr["engine_torque_nm"][k]) * per_nm))
    detect = float(t[np.flatnonzero(tr["ecu_mode"] == TIP_OUT)[0]] - scenario.event_s)
    return float(trace_kpis(tr)["shunt_pct"]), factor, detect


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--gears", type=int, nargs="+", default=[1, 2, 3])
    args = ap.parse_args()
    print("first peak %, S3: the oracle (2 % idle margin, no delay), with the ECU's detection "
          "delay, with its idle clamp, with both; the ECU")
    for perturbation in ("lag-50ms", "lag-100ms"):
        for gear in args.gears:
            case = RobustCase("S3", gear, perturbation)
            ecu, factor, detect = _ecu(case)
            cells = [oracle_tip_out(case, detect_s=d, idle_factor=f).shunt_pct
                     for d, f in ((0.0, None), (detect, None), (0.0, factor), (detect, factor))]
            print(f"{case.label:18s} oracle {cells[0]:5.1f} | +{detect * 1e3:.0f} ms "
                  f"{cells[1]:5.1f} | idle x{factor:.2f} {cells[2]:5.1f} | both {cells[3]:5.1f}"
                  f" | ECU {ecu:5.1f}")


if __name__ == "__main__":
    main()
