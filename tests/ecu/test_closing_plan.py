"""The planned closing: after a tip-in's first peak the slip follows a plan from its value at
the re-engagement to 0 at ``close_plan_steps`` after the event, at a constant rate but for a
soft start and landing, with the clutch torque If x the planned rate above the feed-forward
one. A constant rate spends the flywheel's momentum as the least excess torque that still
relocks in time: that excess is the re-engagement hump."""

import pytest

from ecu.calibration import calibrate
from ecu.controller import actuator_quick, closing_plan, control_steps_for
from ecu.core import initial_state, step
from ecu.modes import REENGAGE, TIP_IN, TIP_IN_BACKLASH, TIP_OUT
from ecu.planned_closing import rise_steps
from ecu.reference_phase import closing_plan as float_plan
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
UNPLANNED = FF.with_changes(close_plan_steps=0)
S1 = load_scenario("tip-in").with_overrides(duration_s=3.0)


def _plan(from_raw, plan_steps, cal=FF):
    return [closing_plan(n, from_raw, plan_steps, cal) for n in range(plan_steps + 2)]


def test_the_shipped_law_plans_its_closing_and_the_paper_law_does_not():
    assert FF.close_plan_steps > FF.close_start_steps > 0
    assert calibrate(vehicle_data(default_params())).close_plan_steps == 0


@pytest.mark.parametrize("from_raw, plan_steps", [(800, 126), (445, 100), (5, 60), (32767, 41)])
def test_the_plan_falls_from_the_entry_slip_to_zero_at_its_end(from_raw, plan_steps):
    plan = _plan(from_raw, plan_steps)
    slips = [p for p, _ in plan]
    assert slips[0] == from_raw
    assert slips[plan_steps] == slips[plan_steps + 1] == 0
    assert all(a >= b for a, b in zip(slips, slips[1:], strict=False))  # never reopens
    assert all(rate >= 0 for _, rate in plan)


def test_the_rate_rises_holds_and_lands_and_its_area_is_the_slip():
    up, land = FF.close_up_steps, FF.close_land_steps
    plan = _plan(800, 126)
    rates = [rate for _, rate in plan]
    assert rates[0] == 0 and rates[up // 2] < rates[up]  # the soft start
    assert len(set(rates[up:126 - land + 1])) == 1  # constant between
    assert rates[126 - land + land // 2] < rates[126 - land] and rates[126] == 0  # the landing
    assert sum(rates) / 256 == pytest.approx(800, abs=3)  # the planned rates close the slip


def test_a_plan_shorter_than_its_start_and_landing_still_reaches_zero_in_time():
    short = FF.close_up_steps + FF.close_land_steps - 5
    assert _plan(600, short)[short][0] == 0
    bare = FF.with_changes(close_up_steps=0, close_land_steps=0)
    plan = _plan(600, 20, bare)
    assert plan[0] == (600, plan[1][1]) and plan[20][0] == 0  # a constant rate throughout
    assert closing_plan(-3, 600, 20, FF) == (0, 0)


def test_the_float_twin_plans_the_same_closing():
    """Within 1.5 LSB: the integer rate is floored to 1/256 LSB per period, and its slip."""
    for n, (slip, rate_q8) in enumerate(_plan(800, 126)):
        want_slip, want_rate = float_plan(FF, n, 800, 126)
        assert slip == pytest.approx(want_slip, abs=1.5)
        assert rate_q8 / 256 == pytest.approx(want_rate, abs=0.02)


def test_a_tip_in_controls_only_through_its_first_peak_and_a_tip_out_as_before():
    for mode in (TIP_IN, TIP_IN_BACKLASH):
        assert control_steps_for(mode, 8000, FF, FF.gear(1)) == FF.close_start_steps
    assert control_steps_for(TIP_OUT, -8000, FF, FF.gear(1)) == FF.control_steps
    assert control_steps_for(TIP_IN, 8000, UNPLANNED, FF.gear(1)) > FF.close_start_steps


def test_a_quick_actuator_is_one_that_follows_more_than_the_gate_of_its_error():
    gate, evidence = FF.close_quick_q8, FF.servo_evidence_raw
    assert actuator_quick(evidence * 2, evidence * 2 * 256 // gate - 10, FF)
    assert not actuator_quick(evidence * 2, evidence * 2 * 256 // gate + 10, FF)
    assert not actuator_quick(evidence - 1, 1, FF)  # not known yet
    assert not actuator_quick(evidence * 2, 1, FF.with_changes(close_quick_q8=0))


def _reengage_entry(cal):
    """The core's state in the period it enters REENGAGE on S1 in 1st gear."""
    log: list = []
    run(S1, cal, ecu_log=log)
    st = initial_state(cal)
    for x, _ in log:
        before = st.mode
        st, _ = step(st, x, cal)
        if st.mode == REENGAGE and before != REENGAGE:
            return st, x
    raise AssertionError("S1 never re-engaged")


def test_the_re_engagement_remembers_the_slip_it_starts_the_plan_from():
    st, x = _reengage_entry(FF)
    slip = x.engine_speed_raw - x.trans_speed_raw
    assert st.close_from_raw == abs(slip) > FF.lock_slip_raw
    assert st.event_steps == FF.close_start_steps


def test_on_s1_the_plan_takes_a_point_off_the_hump_and_relocks_in_time():
    """S1 in 1st gear, nominal: 5.77 % hump without the plan (the falling micro-slip target
    holds the slip through the control phase, then closes it), 4.55 % with it; the relock
    1.91 -> 1.50 s, at the 1.5 s target, and the clutch wears less (1540 -> 1240 J). (At the
    default before hil tune's compass search: 7.07 -> 4.87 %, relock 1.40 -> 1.41 s.)"""
    planned, unplanned = (trace_kpis(run(S1, cal)) for cal in (FF, UNPLANNED))
    assert planned["hump_pct"] < unplanned["hump_pct"] - 1.0
    assert planned["relock_s"] <= 1.5 and planned["relock_s"] < unplanned["relock_s"]
    assert planned["slip_energy_j"] < unplanned["slip_energy_j"]
    assert planned["lockup_jerk_m_s3"] < 2.0


@pytest.mark.parametrize("gear", [1, 2, 3])
def test_each_gear_rises_over_its_share_of_the_rise_and_the_float_twin_the_same(gear):
    """1st gear's rate rises over 0.35 of ``close_up_steps`` (8 periods of 23:
    ``ecu.gear_choices`` says why), the other gears' over all of it; the plan's area is the
    slip either way."""
    g = FF.gear(gear)
    up = rise_steps(g, FF)
    assert up == (8 if gear == 1 else FF.close_up_steps)
    plan = [closing_plan(n, 800, 126, FF, g) for n in range(128)]
    rates = [rate for _, rate in plan]
    assert rates[up - 1] < rates[up] == rates[up + 1]  # full rate from the gear's rise on
    assert sum(rates) / 256 == pytest.approx(800, abs=3)
    for n, (slip, rate_q8) in enumerate(plan):
        want_slip, want_rate = float_plan(FF, n, 800, 126, g.close_up_q8 / 256)
        assert slip == pytest.approx(want_slip, abs=1.5)
        assert rate_q8 / 256 == pytest.approx(want_rate, abs=0.02)
