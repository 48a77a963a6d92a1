"""The robustness benchmark, reduced (S1-S3, every gear, five perturbations: 45 in-process
runs), with the shipped calibration: every target met, except the misses recorded in
``robust_known_misses.json`` -- each no worse than recorded, and each still a miss (a miss
that went away must leave the file: the record is exact, a ratchet that only tightens).

Regenerate after a controller change that improves it:

    python tests/hil/studies/test_robust_benchmark.py --write
"""

from __future__ import annotations

import json
import sys
from functools import cache
from pathlib import Path

from hil.params import build_calibration
from hil.studies import robust
from hil.studies.sweep import run_case

KNOWN = Path(__file__).with_name("robust_known_misses.json")
REDUCED = (("S1", "S2", "S3"), None, ("nominal", "lag-100ms", "delay-10ms", "gross", "mu-15%"))
#: a recorded miss may vary this much (relative) before it counts as worse
SLACK = 0.02
#: why each kind of miss is accepted for now (issue 15's closing note has the numbers)
WHY = {
    "shunt_pct": "the first peak: the clutch is still locked while the event is detected "
                 "(40 ms), so the shaft winds up before it slips; worst with a slow actuator",
    "hump_pct": "S2 in 1st gear: the engine crosses the backlash 34 rad/s ahead, and "
                "spending that by the 1.5 s relock takes a 5.7 % excess at the least "
                "(hil/studies/hump_floor.py); a tip-out behind a 0.1 s actuator in 1st gear: "
                "a period's sampling already sends the shaft through its backlash gap "
                "(hil/studies/release_bound.py's sampled oracle)",
    "relock_s": "nominal relock in 1.5-1.7 s: the tuner traded it for a gentler lock-up",
    "slip_energy_j": "S1 nominal in 1st gear, 1446 J against 1410: 3 % more wear than the "
                     "paper's programme, for a first peak of 4.3 % instead of its 9.8 % "
                     "overshoot",
    "lockup_jerk_m_s3": "low friction: the I-correction is still high when the clutch locks",
    "overshoot_pct": "tip-out with a slow or late actuator: the clutch opens after the shaft "
                     "has unwound into its backlash; with 0.1 s even a release oracle gets "
                     "12.6 / 10.5 / 7.1 % in gears 1-3, 19.7 / 10.5 / 7.1 % holding the idle "
                     "clamp an ECU blind to the friction must (hil/studies/release_bound.py)",
}


@cache
def misses() -> dict[tuple[str, str], float | None]:
    cal_json = build_calibration({}).to_json()
    results = [(c, run_case(c.case(cal_json))) for c in robust.cases(*REDUCED)]
    return {(lim.kpi + ("" if not lim.scenarios else "@" + ",".join(lim.scenarios)),
             case.label): value for lim, case, value in robust.violations(results)}


def known() -> dict[tuple[str, str], float | None]:
    data = json.loads(KNOWN.read_text(encoding="utf-8"))
    return {(m["kpi"], m["case"]): m["value"] for m in data["misses"]}


def test_no_target_is_missed_that_is_not_recorded():
    new = sorted(set(misses()) - set(known()))
    assert new == [], f"new misses of the robustness targets: {new}"


def test_no_recorded_miss_got_worse():
    worse = {k: (v, known()[k]) for k, v in misses().items() if k in known()
             and known()[k] is not None and (v is None or v > known()[k] * (1 + SLACK))}
    assert worse == {}


def test_every_recorded_miss_is_still_a_miss():
    gone = sorted(set(known()) - set(misses()))
    assert gone == [], f"met now, remove from {KNOWN.name}: {gone}"


def test_every_kind_of_recorded_miss_has_its_reason():
    kinds = {k.split("@")[0] for k, _ in known()}
    assert kinds and kinds <= set(WHY)


if __name__ == "__main__" and "--write" in sys.argv:
    rows = [{"kpi": k, "case": c, "value": v} for (k, c), v in sorted(misses().items())]
    KNOWN.write_text(json.dumps({"calibration": "shipped (hil.params.build_calibration)",
                                 "matrix_version": robust.MATRIX_VERSION, "misses": rows},
                                indent=1) + "\n", encoding="utf-8")
    print(f"wrote {len(rows)} misses to {KNOWN}")
