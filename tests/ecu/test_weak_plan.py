"""On a clutch found weak a tip-in's planned closing is longer, graded by how weak
(:func:`ecu.planned_closing.plan_steps_for`, ``close_weak_excess_q12``,
``close_weak_span_q12``).

A weak clutch slips more before the learner has its friction, so the plan starts from more
slip and the clutch torque rises further into it: T50 in 1st gear on a clutch 15 % weak
humped 6.5 % against 4.6 % on the calibrated one, and 5.2 % is the least that still relocks
by 1.5 s. A perturbed case may relock by 2.5 s, so the plan takes longer there."""

from __future__ import annotations

import pytest

from ecu.calibration import calibrate
from ecu.friction import applied_scale
from ecu.planned_closing import closing_plan, plan_steps_for, planned_excess_unm
from ecu.reference_phase import plan_periods
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
OFF = FF.with_changes(close_weak_span_q12=0)
ENTRY = 21  # periods: the control phase's 0.2 s and the detection's period
STEP_UNM = 40 * 1_000_000  # T50's engine torque step, 10 -> 50 N m
NOMINAL = FF.close_plan_steps - ENTRY
LONGEST = FF.close_plan_slow_steps - ENTRY
FOLLOWS = (2000, 5100)  # response sums (0.1 N): the nominal 20 ms actuator, not slow
ONE = 4096  # the friction factor 1.0 (Q12)
WEAK = ONE + FF.close_weak_span_q12  # an applied mu_c / mu of 1.10: all of the way
T50 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=1, torque_to_nm=50.0)


def _plan(factor_q12: int, from_raw: int = 400, cal=FF) -> int:
    return plan_steps_for(ENTRY, *FOLLOWS, factor_q12, from_raw, STEP_UNM, FF.gear(1), cal)


def _constant_excess_unm(plan: int, from_raw: int) -> int:
    """The planned excess in the plan's constant-rate middle."""
    _, rate_q8 = closing_plan(FF.close_up_steps + 1, from_raw, plan, FF, FF.gear(1))
    return planned_excess_unm(rate_q8, FF.gear(1), FF)


def test_the_shipped_calibration_stretches_all_the_way_at_0_10_above_1_to_2_25_pct():
    assert FF.close_weak_excess_q12 == round(0.0225 * 4096)
    assert FF.close_weak_span_q12 == round(0.10 * 4096)


@pytest.mark.parametrize("factor_q12", [ONE, ONE - 600, 2867])
@pytest.mark.parametrize("from_raw", [100, 500, 32767])
def test_a_clutch_as_strong_as_calibrated_or_stronger_keeps_the_nominal_plan(factor_q12, from_raw):
    assert _plan(factor_q12, from_raw) == NOMINAL


def test_the_learners_deadband_is_not_weakness():
    """The applied factor is the learnt one less the 2 % deadband towards 1: within it, 1."""
    assert applied_scale(ONE + FF.friction_deadband_q12, FF) == ONE
    assert applied_scale(ONE + FF.friction_deadband_q12 + 40, FF) == ONE + 40


def test_all_of_the_way_it_is_the_shortest_plan_whose_excess_is_2_25_pct_of_the_step():
    """11 rad/s of slip (400 LSB; T50's on a clutch 15 % weak: 13 rad/s): stretched until J
    times its rate is 2.25 % of the step, and one period less would ask for more."""
    cap_unm = STEP_UNM * FF.close_weak_excess_q12 / 4096
    plan = _plan(WEAK)
    assert NOMINAL < plan < LONGEST
    assert _constant_excess_unm(plan, 400) <= cap_unm * 1.005  # the rate's rounding
    assert _constant_excess_unm(plan - 1, 400) > cap_unm
    assert _plan(WEAK + 400) == plan  # past the span: no further


def test_the_stretch_grows_with_the_weakness_a_period_at_a_time():
    """Graded, not gated: as the factor settles the plan never jumps."""
    plans = [_plan(f) for f in [*range(ONE, WEAK, 4), WEAK]]
    assert plans[0] == NOMINAL and plans[-1] == _plan(WEAK)
    assert all(0 <= b - a <= 1 for a, b in zip(plans, plans[1:], strict=False))
    half = _plan(ONE + FF.close_weak_span_q12 // 2)
    assert abs(half - (NOMINAL + plans[-1]) / 2) <= 1


def test_off_with_no_span_and_never_past_the_longest_or_for_a_fall_in_torque():
    assert _plan(WEAK, cal=OFF) == NOMINAL
    assert _plan(WEAK, 32767) == LONGEST
    assert plan_steps_for(ENTRY, *FOLLOWS, WEAK, 400, 0, FF.gear(1), FF) == NOMINAL
    assert plan_steps_for(ENTRY, *FOLLOWS, WEAK, 400, -STEP_UNM, FF.gear(1), FF) == NOMINAL


def test_behind_a_slow_actuator_on_a_weak_clutch_the_longer_of_the_two_plans():
    slow = (2000, 20000)  # 0.1 of its error per period: a 0.1 s actuator
    both = plan_steps_for(ENTRY, *slow, WEAK, 300, STEP_UNM, FF.gear(1), FF)
    slow_only = plan_steps_for(ENTRY, *slow, ONE, 300, STEP_UNM, FF.gear(1), FF)
    assert both == max(slow_only, _plan(WEAK, 300)) == slow_only  # its share is the smaller
    assert both > _plan(WEAK, 300) > NOMINAL


@pytest.mark.parametrize("factor", [1.0, 1.05, 1.10, 1.15, 1.3])
@pytest.mark.parametrize("from_raw", [100, 500, 1300])
def test_the_float_twin_plans_the_same_length_within_a_period(factor, from_raw):
    want = _plan(int(round(ONE * factor)), from_raw)
    j_share, up_share = FF.gear(1).close_j_q8 / 256, FF.gear(1).close_up_q8 / 256
    got = plan_periods(FF, ENTRY, float(from_raw), STEP_UNM * 1e-6, j_share, False, factor,
                       up_share)
    assert abs(got - want) <= 1


def _t50_with_and_without(mu_scale: float) -> tuple:
    """T50 in 1st gear on a clutch ``mu_scale`` of the calibrated friction: the shipped
    calibration's run and the nominal plan's."""
    return tuple(run(T50, cal, mu_scale=mu_scale) for cal in (FF, OFF))


def test_on_a_clutch_15_pct_weak_t50_in_first_gear_humps_under_5_pct_by_2_5_s():
    """Measured: hump 3.4 % against 5.6 % on the nominal plan (6.9 % before the friction was
    learnt in fewer periods), relock 2.29 s against 1.52 s; the slip energy is the cost,
    0.64 kJ against 0.43 kJ."""
    weak, nominal = map(trace_kpis, _t50_with_and_without(0.85))
    assert nominal["hump_pct"] > 5.0 > weak["hump_pct"] + 1.0
    assert nominal["relock_s"] + 0.5 < weak["relock_s"] < 2.5
    assert weak["slip_energy_j"] > nominal["slip_energy_j"]


@pytest.mark.parametrize("mu_scale", [1.0, 1.15])
def test_on_the_calibrated_clutch_or_a_stronger_one_the_run_is_unchanged(mu_scale):
    on, off = _t50_with_and_without(mu_scale)
    assert (on["clutch_torque_nm"] == off["clutch_torque_nm"]).all()
    assert trace_kpis(on)["relock_s"] <= 1.5
