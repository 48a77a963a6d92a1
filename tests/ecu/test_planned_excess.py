"""A planned closing's excess torque closes the slip on J, not If
(:func:`ecu.planned_closing.planned_excess_unm`, :attr:`ecu.calibration.GearCal.close_j_q8`).

An excess E above the locked torque slows the engine (E / If) and speeds up the car's side
(E / Jc, Jc = Ic / n^2), so the slip closes at E / J, J = If Jc / (If + Jc). With If alone the
plan asked 1st gear for 19 % too much: the slip ran ahead of the plan, the P-term pulled the
torque back through the closing, and the excess came early, where the hump is measured."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ecu.calibration import calibrate
from ecu.planned_closing import planned_excess_unm
from ecu.reference_phase import gear_factors
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

V = vehicle_data(default_params())
FF = calibrate(V, law="feedforward")
ON_IF = FF.with_changes(gears=tuple(replace(g, close_j_q8=256) for g in FF.gears))


@pytest.mark.parametrize("gear", [1, 2, 3])
def test_each_gear_takes_the_car_sides_share_of_the_flywheel(gear):
    jc = V.vehicle_inertia_kg_m2 / V.gear_ratios[gear] ** 2
    assert FF.gear(gear).close_j_q8 == round(256 * jc / (V.flywheel_inertia_kg_m2 + jc))
    assert gear_factors(FF.gear(gear))[3] == FF.gear(gear).close_j_q8 / 256


def test_the_share_is_largest_in_first_gear_and_the_paper_law_gets_it_too():
    """The car's side through the ratio is smallest in 1st gear: J is 16 % below If there,
    3 % in 3rd; the share is physics, not a choice, so every law's table carries it."""
    shares = [FF.gear(g).close_j_q8 for g in (1, 2, 3)]
    assert shares == sorted(shares) and shares[0] == 214 and shares[-1] < 256
    assert [g.close_j_q8 for g in calibrate(V).gears] == shares


def test_the_excess_is_if_times_the_rate_times_the_share():
    rate_q8 = 956  # slip LSB per period, Q8: T50 in 1st gear's planned rate
    on_if = planned_excess_unm(rate_q8, None, FF)
    assert on_if == round(rate_q8 * FF.friction_if_unm / 256)
    assert planned_excess_unm(rate_q8, FF.gear(1), FF) == round(on_if * 214 / 256)
    assert planned_excess_unm(rate_q8, ON_IF.gear(1), ON_IF) == on_if


def test_on_j_the_first_gear_closing_holds_its_torque_and_humps_less():
    """Measured on T50 in 1st gear: the clutch torque falls 0.18 N m from 0.6 s to 1.3 s after
    the pedal against 0.29 N m on If; hump 5.08 % against 5.40 % (against the rigid car;
    4.57 / 5.03 % against matrix v3's fitted line); relock 1.47 s against 1.44 s."""
    t50 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=1, torque_to_nm=50.0)
    falls, kpis = [], []
    for cal in (FF, ON_IF):
        trace = run(t50, cal)
        t = np.asarray(trace["t_s"]) - t50.event_s
        tc = np.asarray(trace["clutch_torque_nm"])
        falls.append(tc[np.searchsorted(t, 0.6)] - tc[np.searchsorted(t, 1.3)])
        kpis.append(trace_kpis(trace))
    assert falls[0] < 0.75 * falls[1]
    assert kpis[0]["hump_pct"] < kpis[1]["hump_pct"] - 0.2
    assert kpis[1]["relock_s"] < kpis[0]["relock_s"] <= 1.5
