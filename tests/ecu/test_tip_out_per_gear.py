"""A tip-out's feed-forward start and ramp per gear (:attr:`GearCal.tip_out_start_q8`,
:attr:`GearCal.tip_out_ramp_q8`): 3rd gear opens the clutch at once and ramps in 0.10 s, so
its shaft unwinds without the car decelerating past where it settles; a tip-in and the
other gears keep the law's start and ramp."""

from dataclasses import replace

from ecu.calibration import calibrate
from ecu.controller import feedforward_ramp_q16, feedforward_start_q8
from ecu.modes import TIP_IN, TIP_OUT
from ecu.reference_phase import feedforward_ramp, feedforward_start
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
LAWS = FF.with_changes(gears=tuple(replace(g, tip_out_start_q8=256, tip_out_ramp_q8=256)
                                   for g in FF.gears))


def test_third_gear_opens_at_once_and_ramps_faster_at_a_tip_out_only():
    third, first = FF.gear(3), FF.gear(1)
    assert feedforward_start_q8(TIP_OUT, FF, third) == 0 < FF.ff_start_tip_out_q8
    assert feedforward_start_q8(TIP_OUT, FF, first) == FF.ff_start_tip_out_q8
    assert feedforward_ramp_q16(TIP_OUT, FF, third) == round(
        FF.ff_ramp_tip_out_q16 * third.tip_out_ramp_q8 / 256) > FF.ff_ramp_tip_out_q16
    assert feedforward_ramp_q16(TIP_OUT, FF, first) == FF.ff_ramp_tip_out_q16
    for gear in FF.gears:
        assert feedforward_start_q8(TIP_IN, FF, gear) == FF.ff_start_q8
        assert feedforward_ramp_q16(TIP_IN, FF, gear) == FF.ff_ramp_q16


def test_a_ramp_never_stalls_and_a_slow_one_keeps_its_rate():
    slow = FF.with_changes(ff_ramp_tip_out_q16=1,
                           gears=tuple(replace(g, tip_out_ramp_q8=1) for g in FF.gears))
    assert feedforward_ramp_q16(TIP_OUT, slow, slow.gear(1)) == 1
    assert feedforward_ramp(slow, TIP_OUT, 1) == 1.0
    two = FF.with_changes(ff_ramp_tip_out_q16=2)
    assert feedforward_ramp_q16(TIP_OUT, two, two.gear(1)) == 2


def test_without_a_gear_the_tip_out_ramp_is_the_laws():
    assert feedforward_ramp_q16(TIP_OUT, FF, None) == FF.ff_ramp_tip_out_q16


def test_the_float_twin_uses_the_same_start_and_ramp():
    for mode in (TIP_IN, TIP_OUT):
        for gear in FF.gears:
            assert feedforward_start(FF, mode, gear.gear) == feedforward_start_q8(mode, FF, gear)
            assert abs(feedforward_ramp(FF, mode, gear.gear)
                       - feedforward_ramp_q16(mode, FF, gear)) <= 0.5


def test_a_third_gear_tip_out_peaks_lower_with_its_own_ramp():
    """S3 (90 -> 10 N m) in 3rd gear behind a 50 ms actuator: with the law's start and ramp
    the car decelerates 3.7 % past where it settles, with 3rd gear's 3.2 % (measured; tip-out
    target 5 %). Before hil tune cut the idle offset 24.6 -> 7.2 N m the law's was outside
    (6.5 against 4.9 %). Nominal and with a period of sensor delay both are inside (0 / 1.6 %
    with its own, 0 / 1.7 % with the law's): the tip-out detected a period sooner and the
    idle clamp's margin and offset no longer summed took the rest (docs/ecu.md)."""
    s3 = load_scenario("tip-out").with_overrides(duration_s=3.0, gear=3)
    own, laws = (trace_kpis(run(s3, cal, actuator_tau_s=0.05)) for cal in (FF, LAWS))
    assert laws["shunt_pct"] - 0.3 > own["shunt_pct"] and own["shunt_pct"] < 5.0
    for delay_s, limit in ((0.0, 3.0), (0.010, 5.0)):
        own, laws = (trace_kpis(run(s3, cal, input_delay_s=delay_s)) for cal in (FF, LAWS))
        assert own["shunt_pct"] < limit and own["shunt_pct"] <= laws["shunt_pct"]
