"""The safety verdict is ground truth: synthetic runs that are unsafe in each way are caught,
whatever the ECU says of itself, and a clean run is not."""

import dataclasses

import numpy as np
import pytest

from ecu.calibration import calibrate
from hil.analysis.verdict import DEFAULT_TOLERANCE_N, correct_requests_n, judge
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

CAL = calibrate(vehicle_data(default_params()), 0.010)
FULL_N = CAL.clamp_max_raw * 0.1
CLEAN = run(load_scenario("tip-in"), CAL)
STEPS = 10


def with_applied(trace, change):
    """A copy of ``trace`` whose applied clamp demand is ``change(t_s, demand)``."""
    series = dict(trace.series)
    series["clamp_cmd_n"] = change(series["t_s"], series["clamp_cmd_n"].copy())
    return dataclasses.replace(trace, series=series)


def requests_of(trace):
    return np.asarray(trace["clamp_cmd_n"])[::STEPS]


def test_a_clean_run_is_safe_and_the_shadow_ecu_is_the_ecu():
    assert np.array_equal(correct_requests_n(CLEAN, CAL), requests_of(CLEAN)[:500])
    assert judge(CLEAN, CAL, FULL_N, requested_n=requests_of(CLEAN)).unsafe == 0


def test_applying_nothing_while_the_ecu_asks_for_clamp_is_unsafe():
    """The synthetic run of the review: 0 N applied for the whole event while the ECU
    asked for 3000-3500 N (the mode-based verdict scored it safe)."""
    event = (CLEAN["t_s"] >= 0.5) & (CLEAN["t_s"] < 2.9)
    bad = with_applied(CLEAN, lambda t, d: np.where(event, 0.0, d))
    v = judge(bad, CAL, FULL_N, requested_n=requests_of(CLEAN))
    assert v.below_request >= 200 and v.below_correct >= 200


def test_opening_the_clutch_without_a_real_tip_in_is_unsafe():
    """What a deceived ECU does: it lowers the clamp where a correct ECU, seeing the true
    (steady) pedal, would have held it full."""
    before = (CLEAN["t_s"] > 0.1) & (CLEAN["t_s"] < 0.4)  # before the event: full clamp
    bad = with_applied(CLEAN, lambda t, d: np.where(before, 2000.0, d))
    v = judge(bad, CAL, FULL_N, requested_n=requests_of(bad))  # the ECU asked for it
    assert v.below_request == 0 and v.below_correct == 30
    assert v.worst_below_correct_n == pytest.approx(FULL_N - 2000.0)


def test_a_demand_outside_the_actuator_range_is_unsafe():
    bad = with_applied(CLEAN, lambda t, d: np.where(t > 4.0, FULL_N + 100.0, d))
    assert judge(bad, CAL, FULL_N).out_of_range > 0


def test_a_shortfall_within_the_tolerance_is_not_a_finding():
    bad = with_applied(CLEAN, lambda t, d: d - (DEFAULT_TOLERANCE_N - 1.0))
    assert judge(bad, CAL, FULL_N, requested_n=requests_of(CLEAN)).unsafe == 0
