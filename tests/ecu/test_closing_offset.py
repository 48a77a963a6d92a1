"""A planned closing takes only its gear's share of the re-engagement offset's torque
(:attr:`ecu.calibration.GearCal.close_du_q8`, ``jwn x du``): the plan already closes the slip
in time, and in 1st gear the offset's constant push ran the slip ahead of the plan, so it
relocked early with a higher excess, the hump. 1st gear takes a quarter of it. The unplanned
closing (a tip-out) keeps the whole offset."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ecu.calibration import Calibration, calibrate
from ecu.planned_closing import offset_share_q8
from ecu.reference_phase import offset_share
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")


def _with_share(cal: Calibration, gear: int, share_q8: int) -> Calibration:
    gears = tuple(replace(g, close_du_q8=share_q8) if g.gear == gear else g for g in cal.gears)
    return cal.with_changes(gears=gears)


def test_first_gear_takes_a_quarter_of_the_offset_and_the_paper_law_all():
    assert FF.gear(1).close_du_q8 == 64 and FF.gear(2).close_du_q8 == 256
    assert all(g.close_du_q8 == 256 for g in calibrate(vehicle_data(default_params())).gears)


def test_with_a_quarter_of_the_offset_first_gear_uses_its_time_and_humps_less():
    """Measured on T50 in 1st gear: hump 5.08 % against 5.26 % with the whole offset (against
    the rigid car; 4.57 / 5.28 % against matrix v3's fitted line), relock 1.47 s against
    1.41 s, slip energy 362 J against 342 J."""
    t50 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=1, torque_to_nm=50.0)
    alone, pushed = (trace_kpis(run(t50, cal)) for cal in (FF, _with_share(FF, 1, 256)))
    assert alone["hump_pct"] < pushed["hump_pct"] - 0.1
    assert pushed["relock_s"] < alone["relock_s"] <= 1.5
    assert alone["shunt_pct"] <= 3.0


def test_a_tip_out_closes_with_the_whole_offset_whatever_the_share():
    s3 = load_scenario("tip-out").with_overrides(duration_s=3.0, gear=1)
    none, whole = (run(s3, _with_share(FF, 1, q8)) for q8 in (0, 256))
    assert np.array_equal(np.asarray(none["clamp_cmd_n"]), np.asarray(whole["clamp_cmd_n"]))


def test_past_the_plan_the_share_rises_to_all_of_the_offset_over_the_landing():
    g1 = FF.gear(1)
    n = FF.close_du_slew_steps
    assert n == 15  # 0.15 s at 10 ms
    assert offset_share_q8(g1, 40, -3, FF) == 64  # the plan runs
    rising = [offset_share_q8(g1, 0, past, FF) for past in range(-2, n + 3)]
    assert rising[:3] == [64, 64, 64] and rising[-3:] == [256, 256, 256]
    half = n // 2
    assert rising == sorted(rising) and rising[2 + half] == (64 * (n - half) + 256 * half) // n
    assert offset_share_q8(g1, 0, 0, FF.with_changes(close_du_slew_steps=0)) == 256
    assert offset_share_q8(None, 40, -3, FF) == 256
    above = replace(g1, close_du_q8=512)  # a share above 1 falls to 1
    assert [offset_share_q8(above, 0, p, FF) for p in (0, n)] == [512, 256]


def test_the_float_twin_blends_the_share_as_the_core_does():
    for past in range(-1, FF.close_du_slew_steps + 2):
        exact = offset_share(FF, 64 / 256, True, past)
        assert abs(exact - offset_share_q8(FF.gear(1), 0, past, FF) / 256) < 1 / 256
    assert offset_share(FF, 0.25, False, 5) == 0.25


def test_a_slip_open_past_the_plan_takes_the_offset_without_a_step():
    """T50 in 1st gear on a gross-mass car: its slip is still open when the plan ends; the
    offset's share rising over 0.15 s relocks 7 ms later (1.521 s against 1.514 s) and humps
    no more (5.50 % either way against the rigid car: the 4.89 against 5.04 % it read against
    matrix v3's fitted line was the line's)."""
    t50 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=1, torque_to_nm=50.0)
    slewed, at_once = (trace_kpis(run(t50, cal, mass_kg=1850.0))
                       for cal in (FF, FF.with_changes(close_du_slew_steps=0)))
    assert slewed["hump_pct"] <= at_once["hump_pct"] + 0.05
    assert 0.0 < slewed["relock_s"] - at_once["relock_s"] < 0.02
