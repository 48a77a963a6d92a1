"""A planned closing takes only its gear's share of the re-engagement offset's torque
(:attr:`ecu.calibration.GearCal.close_du_q8`, ``jwn x du``): the plan already closes the slip
in time, and in 1st gear the offset's constant push ran the slip ahead of the plan, so it
relocked early with a higher excess, the hump. 1st gear takes a quarter of it. The unplanned
closing (a tip-out) keeps the whole offset."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ecu.calibration import Calibration, calibrate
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
    """Measured on T50 in 1st gear: hump 4.57 % against 5.28 % with the whole offset, relock
    1.47 s against 1.41 s, slip energy 362 J against 342 J."""
    t50 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=1, torque_to_nm=50.0)
    alone, pushed = (trace_kpis(run(t50, cal)) for cal in (FF, _with_share(FF, 1, 256)))
    assert alone["hump_pct"] < 5.0 < pushed["hump_pct"]
    assert pushed["relock_s"] < alone["relock_s"] <= 1.5
    assert alone["shunt_pct"] <= 3.0


def test_a_tip_out_closes_with_the_whole_offset_whatever_the_share():
    s3 = load_scenario("tip-out").with_overrides(duration_s=3.0, gear=1)
    none, whole = (run(s3, _with_share(FF, 1, q8)) for q8 in (0, 256))
    assert np.array_equal(np.asarray(none["clamp_cmd_n"]), np.asarray(whole["clamp_cmd_n"]))
