"""Each benchmark miss against its bound (:mod:`hil.studies.miss_bounds`): out of reach when
the bound itself misses the target, else the controller's; and the new readings beside the
bounds (the hump floor by the ECU's own relock, the release oracle given the ECU's
handicaps)."""

from __future__ import annotations

import pytest

from hil.params import build_calibration
from hil.studies import robust
from hil.studies.hump_floor import budget, floor_rows
from hil.studies.miss_bounds import classify, counts
from hil.studies.release_bound import ecu_handicaps, oracle_tip_out
from hil.studies.robust_report import fmt_miss
from tests.hil.studies.test_hump_floor import _trace


def _summary(misses, floors=(), releases=()):
    return {"misses": list(misses), "hump_floor": list(floors),
            "release_oracle": list(releases)}


def _miss(kpi, case, value, limit):
    return {"kpi": kpi, "case": case, "value": value, "limit": limit, "what": kpi}


def test_a_hump_whose_floor_by_its_relock_misses_too_is_out_of_reach():
    rows = classify(_summary(
        [_miss("hump_pct", "S2/g1/nominal", 6.4, 5.0), _miss("hump_pct", "T50/g1/gross", 5.1, 5.0)],
        [{"case": "S2/g1/nominal", "floor_at_relock_pct": 5.9},
         {"case": "T50/g1/gross", "floor_at_relock_pct": 4.3}]))
    assert [(r["case"], r["bound"], r["out_of_reach"]) for r in rows] == [
        ("S2/g1/nominal", 5.9, True), ("T50/g1/gross", 4.3, False)]
    assert counts(rows) == {"misses": 2, "out_of_reach": 1, "controller": 1}


def test_a_slow_tip_outs_peak_and_hump_are_bounded_by_the_sampled_oracle_and_others_by_nothing():
    release = {"case": "S3/g2/lag-100ms", "oracle_shunt_pct": 9.0,
               "sampled_oracle_shunt_pct": 10.5, "sampled_oracle_hump_pct": 4.0,
               "handicapped_oracle_shunt_pct": 10.5}
    rows = classify(_summary(
        [_miss("shunt_pct", "S3/g2/lag-100ms", 10.5, 8.0),
         _miss("overshoot_pct", "S3/g2/lag-100ms", 10.5, 5.0),
         _miss("hump_pct", "S3/g2/lag-100ms", 6.0, 5.0),  # its oracle's hump meets 5 %
         _miss("shunt_pct", "S2/g1/mu+15%", 8.4, 8.0)],  # a tip-in's first peak: none
        releases=[release]))
    assert [r["out_of_reach"] for r in rows] == [True, True, False, False]
    assert [r["bound"] for r in rows] == [10.5, 10.5, 4.0, None]
    assert rows[0]["bound_from"] == "sampled release oracle"


def test_an_oracle_that_meets_the_target_leaves_the_miss_to_the_controller():
    """A first peak of 15 % whose sampled oracle peaks at 7.25 %, under the 8 % first-peak
    target and over the 5 % tip-out overshoot target."""
    release = {"case": "S3/g2/worst-lively", "sampled_oracle_shunt_pct": 7.25}
    rows = classify(_summary([_miss("shunt_pct", "S3/g2/worst-lively", 15.0, 8.0),
                              _miss("overshoot_pct", "S3/g2/worst-lively", 15.0, 5.0)],
                             releases=[release]))
    assert [r["out_of_reach"] for r in rows] == [False, True]


def test_the_oracle_acting_at_the_pedals_instant_bounds_nothing():
    """No ECU sees the pedal before it samples it: without the sampled oracle's reading a
    tip-out's miss has no bound."""
    release = {"case": "S3/g2/worst-lively", "oracle_shunt_pct": 9.0}
    rows = classify(_summary([_miss("shunt_pct", "S3/g2/worst-lively", 15.0, 8.0)],
                             releases=[release]))
    assert rows[0]["bound"] is None and not rows[0]["out_of_reach"]


def test_the_floor_by_a_later_relock_is_lower_and_by_the_target_the_same():
    trace = _trace(20.0, 0.25, 60.0)
    by_target, later = (budget(trace, 0.17, relock_s=r) for r in (1.5, 2.0))
    assert by_target["floor_at_relock_pct"] == pytest.approx(by_target["floor_pct"])
    assert later["floor_at_relock_pct"] == pytest.approx(by_target["floor_pct"] * 1.25 / 1.75)
    assert budget(trace, 0.17)["floor_at_relock_pct"] is None


def test_the_floor_rows_take_the_missed_perturbed_tip_ins_too():
    selected = robust.cases(["T50", "S3"], [1], ["nominal", "gross", "curb"])
    rows = floor_rows(selected, build_calibration({}), missed={"T50/g1/gross", "S3/g1/curb"})
    assert [(r["case"], r["nominal"]) for r in rows] == [("T50/g1/nominal", True),
                                                          ("T50/g1/gross", False)]
    assert all(r["floor_at_relock_pct"] is not None for r in rows)


def test_the_ecus_handicaps_a_period_of_detection_and_a_clamp_above_the_need_cost_the_oracle():
    """S3 in 1st gear behind a 0.1 s actuator: the ECU detects after 11 ms and holds 1.13x
    the capacity the engine torque needs; given both, the oracle peaks at 27.8 % against
    12.6 % (the ECU: 25.1 %)."""
    case = robust.RobustCase("S3", 1, "lag-100ms")
    detect, factor = ecu_handicaps(case, build_calibration({}))
    assert 0.0 < detect <= 0.020 and 1.0 < factor < 1.5
    free = oracle_tip_out(case).shunt_pct
    assert oracle_tip_out(case, detect_s=detect, idle_factor=factor).shunt_pct > free


@pytest.mark.parametrize("value, limit, shown", [
    (5.0003, 5.0, "5.0003"),  # 3 digits would read 5 against a target of 5
    (6.623, 5.0, "6.62"), (12.57, 8.0, "12.6"), (None, 2.5, "never"),
    (5.0000000001, 5.0, "5"),  # past 7 digits: the page's table is no place for more
])
def test_a_missed_value_shows_the_digits_that_tell_it_from_its_target(value, limit, shown):
    assert fmt_miss(value, limit) == shown
