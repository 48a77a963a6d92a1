"""A tip-in's feed-forward rise (``ff_rise_unm``, :func:`ecu.controller.feedforward_along`): the
torque climbs from where the event dropped it by at most the rise a period, as fast as the
engine's torque, instead of a share of a span that moves with the engine, so the slip stops
growing once the clutch carries the desired acceleration's torque; tip-outs keep their ramp.
Above 1st gear it leaves a smaller slip, a smaller hump and less wear (1st gear: the same)."""

from __future__ import annotations

import numpy as np
import pytest

from ecu.calibration import calibrate
from ecu.controller import feedforward_along, feedforward_ramp_q16
from ecu.modes import TIP_IN, TIP_IN_BACKLASH, TIP_OUT
from ecu.reference_phase import feedforward_along as float_along
from ecu.units import UNM
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
START, TARGET = 6_000_000, 80_000_000  # uNm: 6 and 80 N m


@pytest.mark.parametrize("mode", [TIP_IN, TIP_IN_BACKLASH])
def test_a_tip_in_rises_by_the_rise_a_period_and_stops_at_its_target(mode):
    along = [feedforward_along(START, TARGET, mode, k, FF, FF.gears[0]) for k in range(12)]
    assert along[0] == START
    steps = np.diff(along)
    assert steps.max() == FF.ff_rise_unm and (steps >= 0).all()
    assert along[-1] == TARGET and max(along) == TARGET


def test_a_target_below_the_start_is_taken_at_once():
    assert feedforward_along(TARGET, START, TIP_IN, 1, FF, FF.gears[0]) == START


def test_a_tip_out_and_a_calibration_without_a_rise_move_by_the_ramps_share():
    for mode, cal in ((TIP_OUT, FF), (TIP_IN, FF.with_changes(ff_rise_unm=0))):
        rate = feedforward_ramp_q16(mode, cal, cal.gears[0])
        k = max(1, 32768 // rate)  # about half the ramp
        share = feedforward_along(START, TARGET, mode, k, cal, cal.gears[0])
        assert share == pytest.approx(START + (TARGET - START) * k * rate / 65536, abs=1)


def test_the_float_twin_rises_alike():
    for k in range(12):
        fixed = feedforward_along(START, TARGET, TIP_IN, k, FF, FF.gears[0]) * UNM
        assert float_along(FF, TIP_IN, k, 1, START * UNM, TARGET * UNM) == pytest.approx(fixed)


@pytest.mark.parametrize("gear", [2, 3])
def test_above_first_gear_the_rise_leaves_less_slip_a_smaller_hump_and_less_wear(gear):
    """Measured: S1 in 2nd / 3rd gear slips 13.4 / 12.1 rad/s against 17.3 / 16.9 with the
    ramp alone, humps 2.63 / 2.89 % against 3.46 / 3.82 % and wears 885 / 830 J against
    1178 / 1240 J."""
    s1 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=gear)
    risen, ramped = (run(s1, cal) for cal in (FF, FF.with_changes(ff_rise_unm=0)))
    assert np.abs(risen["slip_rad_s"]).max() < 0.85 * np.abs(ramped["slip_rad_s"]).max()
    kr, kp = trace_kpis(risen), trace_kpis(ramped)
    assert kr["hump_pct"] < kp["hump_pct"] - 0.5
    assert kr["slip_energy_j"] < 0.8 * kp["slip_energy_j"]
    assert kr["relock_s"] <= 1.5 and kr["shunt_pct"] <= 3.0
