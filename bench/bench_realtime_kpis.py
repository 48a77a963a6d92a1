"""Real time against lock-step on S1: the spread of the KPIs over N real-time runs, every
error counter, the ECU's sampling delay and the host's stalls.

    python bench/bench_realtime_kpis.py [--runs 10] [--param law=paper]

Prints one line per run and a summary; the figures the README and the real-time test's
tolerance cite come from this command.
"""

from __future__ import annotations

import argparse

from hil.analysis.kpi import trace_kpis
from hil.params import build_calibration, parse_params
from hil.rig import run_rig
from hil.rig.mil import run
from hil.spec import RunSpec
from plant.scenario import load_scenario


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--param", action="append", default=[], help="ECU choices (law=paper)")
    args = ap.parse_args()
    scen = load_scenario("tip-in")
    cal = build_calibration(parse_params(args.param)[2])
    lock = trace_kpis(run(scen, cal))
    print(f"calibration: {' '.join(args.param) or 'shipped'}")
    print(f"lock-step (= in-process loop): overshoot {lock['overshoot_pct']:.2f} %, first peak "
          f"{lock['shunt_pct']:.2f} %, hump {lock['hump_pct']:.2f} %, slip area "
          f"{lock['slip_area_rad']:.1f} rad, relock "
          f"{lock['relock_s']:.3f} s")
    overs, slips, shunts, humps = [], [], [], []
    for i in range(args.runs):
        res = run_rig(RunSpec(scen, cal, "realtime"))
        k = trace_kpis(res.trace)
        errors = {n: c for n, c in res.error_counts().items() if c}
        age = res.ecu["sample_age_ms"]
        overs.append(k["overshoot_pct"])
        slips.append(k["slip_area_rad"])
        shunts.append(k["shunt_pct"])
        humps.append(k["hump_pct"])
        print(f"run {i + 1:2d}: overshoot {k['overshoot_pct']:6.2f} %, first peak "
              f"{k['shunt_pct']:5.2f} %, hump {k['hump_pct']:5.2f} %, slip area "
              f"{k['slip_area_rad']:5.1f} rad, relock {k['relock_s'] or float('nan'):.3f} s; "
              f"errors {errors or 'none'}; sampling delay p50 {age['p50']:.3f} ms p99 "
              f"{age['p99']:.3f} ms; plant paused {res.plant['paused_ms']:.1f} ms in "
              f"{res.plant['overruns']} stalls; host stall {res.host_stall_ms():.1f} ms; ECU "
              f"reply p50 {res.plant['reply_ms']['p50']:.2f} ms, max "
              f"{res.reply_max_ms():.2f} ms")
    print(f"real time, {args.runs} runs: overshoot {min(overs):.2f}-{max(overs):.2f} % "
          f"(lock-step {lock['overshoot_pct']:.2f} %), first peak {min(shunts):.2f}-"
          f"{max(shunts):.2f} % (lock-step {lock['shunt_pct']:.2f} %), hump {min(humps):.2f}-"
          f"{max(humps):.2f} % (lock-step {lock['hump_pct']:.2f} %), slip area "
          f"{min(slips):.1f}-{max(slips):.1f} rad (lock-step {lock['slip_area_rad']:.1f})")


if __name__ == "__main__":
    main()
