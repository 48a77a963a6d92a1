"""The robustness benchmark: a fixed matrix, limits that say which case misses what, a
replay command per case that reproduces it, and a tuner that is deterministic for its seed."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hil.params import build_calibration
from hil.studies import robust, tune
from hil.studies.engine import ClusterSpec
from hil.studies.sweep import run_case
from hil.studies.tune_fleet import TRAINING_FLEET


def test_the_matrix_is_every_scenario_gear_and_perturbation_once():
    cases = robust.cases()
    assert len(cases) == len(robust.SCENARIOS) * len(robust.GEARS) * len(robust.PERTURBATIONS)
    assert len({c.label for c in cases}) == len(cases)
    assert robust.cases(["S1"], [2], ["lag-100ms"]) == [robust.RobustCase("S1", 2, "lag-100ms")]


def _case(label: str) -> robust.RobustCase:
    s, g, p = label.split("/")
    return robust.RobustCase(s, int(g[1:]), p)


def test_a_miss_is_a_value_beyond_its_limit_and_the_nominal_limit_is_stricter():
    ok = {"shunt_pct": 2.0, "hump_pct": 1.0, "relock_s": 1.0, "lockup_jerk_m_s3": 0.5,
          "overshoot_pct": 2.0, "slip_energy_j": 500.0}
    assert robust.violations([(_case("S1/g1/nominal"), ok)]) == []
    nominal_shunt = {**ok, "shunt_pct": 5.0}  # > 3 % nominal, < 8 % worst
    assert [m[0].kpi for m in robust.violations([(_case("S1/g1/nominal"), nominal_shunt)])] \
        == ["shunt_pct"]
    assert robust.violations([(_case("S1/g1/gross"), nominal_shunt)]) == []
    never = {**ok, "relock_s": None, "lockup_jerk_m_s3": None}  # null relock: a miss
    assert [m[0].kpi for m in robust.violations([(_case("S2/g3/gross"), never)])] \
        == ["relock_s"]
    tip_out = {**ok, "overshoot_pct": 6.0}  # the tip-out limit applies to S3 only
    assert len(robust.violations([(_case("S3/g1/gross"), tip_out)])) == 1
    assert robust.violations([(_case("S2/g1/gross"), tip_out)]) == []


def test_the_replay_command_reproduces_the_case(tmp_path):
    case = robust.RobustCase("T50", 2, "lag-100ms")
    cal = build_calibration({"law": "feedforward"})
    path = tmp_path / "cal.json"
    cal.save(path)
    kpis = run_case(case.case(cal.to_json()))
    cmd = robust.replay_command(case, str(path)).split()
    assert cmd[:2] == ["hil", "run"]
    out = subprocess.run([sys.executable, "-m", "hil", *cmd[1:], "--json"],
                         capture_output=True, text=True, timeout=120, check=True)
    replay = json.loads(out.stdout)
    for kpi in ("shunt_pct", "hump_pct", "relock_s", "slip_energy_j"):
        assert replay[kpi] == pytest.approx(kpis[kpi], rel=1e-9), kpi


def test_the_worst_case_per_kpi_and_a_summary_that_names_the_misses():
    results = [(_case("S1/g1/nominal"), {"shunt_pct": 2.0, "relock_s": 1.0}),
               (_case("S1/g2/gross"), {"shunt_pct": 9.0, "relock_s": None})]
    worst = robust.worst(results)
    assert worst["shunt_pct"] == (_case("S1/g2/gross"), 9.0)
    assert worst["relock_s"] == (_case("S1/g2/gross"), None)  # never relocked is the worst
    summary = robust.summary(results)
    assert summary["matrix_version"] == robust.MATRIX_VERSION
    assert {(m["kpi"], m["case"]) for m in summary["misses"]} >= {
        ("shunt_pct", "S1/g2/gross"), ("relock_s", "S1/g2/gross")}
    assert summary["worst"]["shunt_pct"]["replay"].startswith("hil run tip-in --mil")


def test_the_knobs_land_in_the_calibration_in_its_units():
    base = build_calibration({"law": "feedforward"})
    x = [0.5, 0.2, 0.0, 0.3, 40.0, 1.5, 10.0, 0.3, 0.1, 0.5, 5.0, 1.0, 0.3, 13.09, 40.9,
         1.3, 0.5, 0.25, 0.1, 0.08, 0.5, 0.8, 0.75]
    cal = tune.apply(base, x)
    assert cal.ff_start_q8 == 128 and cal.ff_ramp_q16 == round(65536 / 20)
    assert cal.ff_start_tip_out_q8 == 0 and cal.ff_ramp_tip_out_q16 == round(65536 / 30)
    assert cal.gain_tip_in == cal.gain_tip_out == 400
    assert cal.idle_margin_q8 == 384 and cal.idle_offset_unm == 10_000_000
    assert (cal.reengage_du_max, cal.reengage_du_min, cal.control_steps) == (300, 100, 50)
    assert cal.slip_target_raw == 191 and cal.slip_kp_unm == 26180  # 5 rad/s, 1 N m s/rad
    assert cal.slip_release_q16 == round(65536 / 30)
    # 13.09 rad/s^2: 5 LSB (0.0262 rad/s) per 10 ms period; 40.9 rad/s^3: 0.156 LSB more
    # per period each period (40 in Q8)
    assert cal.close_rate_reengage_raw == 5 and cal.close_rate_rise_q8 == 40
    # the plan's end 1.3 s: 130 periods; 0.5 N m s/rad behind it: 13090 uNm per slip LSB
    assert cal.close_plan_steps == 130 and cal.close_kp_unm == 13090
    assert (cal.close_start_steps, cal.close_up_steps, cal.close_land_steps) == (25, 10, 8)
    # 1st gear's share of the rise 0.5 (Q8), the other gears' untouched
    assert [g.close_up_q8 for g in cal.gears] == [128] + [g.close_up_q8 for g in base.gears[1:]]
    assert cal.friction_hedge_q12 == round(0.8 * 4096)  # 0.8 of the learnt friction, Q12
    assert cal.friction_rate_q8 == 192  # 0.75 of the way to each period's estimate, Q8
    assert len(x) == len(tune.PARAMETERS)


def test_a_missed_nominal_target_outweighs_several_corner_misses():
    """The score counts a nominal miss NOMINAL_WEIGHT times: a calibration that meets the
    nominal car's relock target and misses it on a heavy car beats the reverse."""
    late = {"relock_s": 2.7}  # a miss on any car
    nominal_miss = [(_case("S1/g1/nominal"), late), (_case("S1/g1/gross"), {"relock_s": 1.0})]
    corner_misses = [(_case("S1/g1/nominal"), {"relock_s": 1.0})] + [
        (_case(f"S1/g1/{p}"), late) for p in ("gross", "curb", "grade+5%")]
    assert 1.0 < tune.NOMINAL_WEIGHT
    assert tune.score(corner_misses) < tune.score(nominal_miss)
    # a miss counts 1 plus its squared excess over the bound it missed: 2.5 s on a heavy
    # car, 1.5 s on the nominal one
    one = tune.score([(_case("S1/g1/gross"), late)]) - tune.score([(_case("S1/g1/gross"),
                                                                     {"relock_s": 1.0})])
    assert one == pytest.approx(1.0 + (2.7 / 2.5 - 1.0) ** 2)
    assert tune.score(nominal_miss) - tune.score(corner_misses[:1]) == pytest.approx(
        tune.NOMINAL_WEIGHT * (1.0 + (2.7 / 1.5 - 1.0) ** 2))


def test_a_nominal_miss_nearer_its_target_scores_better():
    """A nominal miss's excess is over the nominal target (3 %), not the worst-case one
    (8 %): measured against 8 %, a first peak of 3.4 % scored worse than one of 4.4 %."""
    nearer, further = (tune.score([(_case("S1/g1/nominal"), {"shunt_pct": pct})])
                       for pct in (3.4, 4.4))
    assert nearer < further
    assert tune.score([(_case("S1/g1/nominal"), {"shunt_pct": 2.9})]) < nearer


def test_the_tuner_is_deterministic_for_its_seed():
    base = build_calibration({"law": "feedforward"})
    cases = robust.cases(["S1"], [1], ["nominal"])
    spec = ClusterSpec(workers=1)
    fleet = (TRAINING_FLEET[0], 2)
    a, ra = tune.tune(base, seed=3, budget=104, cluster=spec, cases=cases, fleet=fleet)
    b, rb = tune.tune(base, seed=3, budget=104, cluster=spec, cases=cases, fleet=fleet)
    assert a == b and [r["x"] for r in ra] == [r["x"] for r in rb]
    assert min(r["score"] for r in ra) <= ra[0]["score"]


def test_the_shipped_default_is_the_file_the_tuner_wrote():
    """docs/tune/calibration.json is what `hil tune --seed 1 --budget 600` wrote (make docs);
    the feed-forward law's defaults must be exactly it, or the tuning and the shipped
    calibration have drifted apart."""
    from pathlib import Path

    from ecu.calibration import Calibration

    written = Calibration.load(Path(__file__).parents[3] / "docs" / "tune" / "calibration.json")
    assert written == build_calibration({"law": "feedforward"})


@pytest.mark.parametrize("args, expected", [
    (("robust", "--scenario", "S9"), "--scenario S9: expected one of S1, S2, S3, T50, T130"),
    (("robust", "--param", "mass_kg=1500"), "--param mass_kg: expected an ECU parameter (the "
     "matrix sets the scenario's and the plant's)"),
    (("tune", "--out", "x.json", "--gear", "7"), "--gear 7: expected one of 1, 2, 3"),
    (("tune", "--out", "x.json", "--budget", "0"), "--budget 0: expected at least 1"),
    (("tune", "--out", "x.json", "--fleet-cars", "-1"), "--fleet-cars -1: expected 0 or more"),
])
def test_bad_input_is_one_line_and_exit_2(args, expected):
    r = subprocess.run([sys.executable, "-m", "hil", *args], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [f"hil: error: {expected}"]


def test_the_search_starts_from_the_base_calibrations_values():
    base = build_calibration({"law": "feedforward"})
    assert tune.apply(base, tune.knobs_of(base)) == base  # the knobs read back exactly
    _, evaluated = tune.tune(base, seed=3, budget=104, cluster=ClusterSpec(workers=1),
                             cases=robust.cases(["S1"], [1], ["nominal"]),
                             fleet=(TRAINING_FLEET[0], 0))
    assert evaluated[0]["x"] == pytest.approx(tune.knobs_of(base))


def test_a_best_that_loses_on_the_held_out_cases_is_not_shipped():
    base = build_calibration({"law": "feedforward"})
    assert tune.winner(base, base)[0] is base  # nothing better found: the base
    worse = base.with_changes(gain_tip_in=1500, gain_backlash=1500, gain_tip_out=1500)
    chosen, why = tune.winner(base, worse, ClusterSpec(workers=1), fleet=(1, 20))
    assert chosen is base and "did not beat it on the held-out cases" in why


def test_a_best_that_buys_cars_with_held_out_cases_is_not_shipped():
    """Held-out scores (matrix, cars): better on the cars and on the sum but worse on the
    benchmark's cases is a trade of the two weights, not a better calibration."""
    shipped = (31.13, 19.56)
    assert not tune.ships((33.1, 15.99), shipped)
    assert not tune.ships((31.0, 19.7), shipped)  # worse on the cars alone
    assert not tune.ships(shipped, shipped)  # a tie keeps the shipped one
    assert tune.ships((31.13, 19.0), shipped) and tune.ships((30.0, 16.0), shipped)
