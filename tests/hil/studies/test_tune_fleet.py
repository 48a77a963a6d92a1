"""The tuner's fleet: cars drawn over every tolerance at once, driving the tip-in and (half as
many) the tip-in across the backlash, each held to the matrix's worst-case targets, scored as
the matrix scores a miss, each scenario's cars weighing as much as the whole matrix; the
winner is checked on cars the search never saw."""

import pytest

from hil.params import build_calibration
from hil.studies import robust, tune
from hil.studies.engine import ClusterSpec
from hil.studies.montecarlo import DEFAULT_DISTRIBUTIONS, draw_cases
from hil.studies.sweep import run_case
from hil.studies.tune_fleet import (
    FLEET_LIMITS,
    FLEET_SCENARIOS,
    FLEET_WEIGHT,
    HELD_OUT_FLEET,
    TRAINING_FLEET,
    fleet_cases,
    fleet_score,
    fleet_shares,
    run_with_cars,
)

WITHIN = {"scenario": "tip-in", "shunt_pct": 3.0, "hump_pct": 4.0, "relock_s": 1.4,
          "lockup_jerk_m_s3": 1.0}


def test_every_car_is_held_to_the_targets_that_hold_for_every_matrix_case():
    """Not S3's tip-out target, S1's slow-actuator one or S1's clutch wear: those hold for
    one scenario or one perturbation of the matrix, not for a car."""
    assert {(lim.kpi, lim.worst) for lim in FLEET_LIMITS} == {
        ("shunt_pct", 8.0), ("hump_pct", 5.0), ("relock_s", 2.5), ("lockup_jerk_m_s3", 2.0)}


def test_a_car_within_every_target_costs_nothing_and_a_miss_costs_as_in_the_matrix():
    assert fleet_score([WITHIN, WITHIN]) == 0.0
    over = {**WITHIN, "shunt_pct": 8.8}  # 10 % over: 1 + 0.1 ** 2
    assert fleet_score([WITHIN, over]) == pytest.approx(FLEET_WEIGHT * 1.01 / 2)
    never = {**WITHIN, "relock_s": None}  # never relocked: a miss at its largest excess
    assert fleet_score([never]) == pytest.approx(FLEET_WEIGHT * 2.0)
    assert fleet_score([]) == 0.0


def test_the_fleet_weighs_as_much_as_the_whole_matrix():
    """Every car just over one target scores as every matrix case just missing one."""
    just_over = {**WITHIN, "hump_pct": 5.0001}
    assert fleet_score([just_over] * 7) == pytest.approx(len(robust.cases()), rel=1e-6)


def test_each_scenarios_cars_weigh_as_much_as_the_whole_matrix_however_many_they_are():
    """Ten tip-in cars within every target and two backlash cars just over one: the backlash
    fleet's mean counts in full, not diluted by the tip-in cars."""
    just_over = {**WITHIN, "scenario": "tip-in-backlash", "hump_pct": 5.0001}
    assert fleet_score([WITHIN] * 10 + [just_over] * 2) == \
        pytest.approx(len(robust.cases()), rel=1e-6)
    assert fleet_score([just_over, {**WITHIN, "hump_pct": 5.0001}]) == \
        pytest.approx(2 * len(robust.cases()), rel=1e-6)


def test_shares_count_each_car_once_per_target():
    cars = [WITHIN, {**WITHIN, "shunt_pct": 9.0, "hump_pct": 6.0}, {**WITHIN, "shunt_pct": 8.1}]
    shares = fleet_shares(cars)
    assert shares["shunt_pct"] == pytest.approx(2 / 3)
    assert shares["hump_pct"] == pytest.approx(1 / 3)
    assert shares["relock_s"] == 0.0


def test_the_held_out_cars_are_the_documented_studys_first_and_none_is_trained_on():
    """The winner's check reads the same cars as ``hil montecarlo tip-in --seed 1`` and
    ``hil montecarlo tip-in-backlash --seed 1``, half as many of the second."""
    seed, n = HELD_OUT_FLEET
    held = fleet_cases((seed, 50), "")
    assert FLEET_SCENARIOS == {"tip-in": 1.0, "tip-in-backlash": 0.5}
    for scenario, count in (("tip-in", 50), ("tip-in-backlash", 25)):
        study = draw_cases(scenario, count, seed, DEFAULT_DISTRIBUTIONS)
        assert [c.params for c in held if c.scenario == scenario] == [c.params for c in study]
    trained = fleet_cases(TRAINING_FLEET, "")
    assert len(trained) == TRAINING_FLEET[1] * 3 // 2
    assert len({c.params for c in trained}) == TRAINING_FLEET[1]  # the same cars, both ways
    assert not {c.params for c in trained} & {c.params for c in fleet_cases(HELD_OUT_FLEET, "")}


def test_every_car_runs_the_candidates_calibration():
    base = build_calibration({"law": "feedforward"})
    cal = base.with_changes(slip_target_raw=base.slip_target_raw // 2)
    car = fleet_cases((TRAINING_FLEET[0], 1), cal.to_json())[0]
    assert run_case(car) != run_case(fleet_cases((TRAINING_FLEET[0], 1), base.to_json())[0])


def test_a_candidate_is_scored_on_its_cases_and_its_cars():
    """The search's score is the matrix's plus the fleet's, from the same candidate."""
    base = build_calibration({"law": "feedforward"})
    cases = robust.cases(["S1"], [1], ["nominal"])
    draw = (TRAINING_FLEET[0], 3)
    row = tune.evaluate(base.to_json(), cases, draw, tune.knobs_of(base))
    cars = [run_case(c) for c in fleet_cases(draw, base.to_json())]
    matrix = tune.score([(cases[0], run_case(cases[0].case(base.to_json())))])
    assert row["fleet_score"] == pytest.approx(fleet_score(cars))
    assert row["score"] == pytest.approx(matrix + fleet_score(cars))


@pytest.mark.slow  # Dask workers
def test_the_matrix_and_each_draws_cars_run_in_one_study_and_come_back_apart():
    cal_json = build_calibration({}).to_json()
    matrix = robust.cases(["S1"], [1], ["nominal"])
    draws = [(TRAINING_FLEET[0], 2), (HELD_OUT_FLEET[0], 1)]
    results, cars = run_with_cars(matrix, draws, cal_json, ClusterSpec(workers=1))
    assert results == [(matrix[0], run_case(matrix[0].case(cal_json)))]
    assert cars == [[run_case(c) for c in fleet_cases(d, cal_json)] for d in draws]
