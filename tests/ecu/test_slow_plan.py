"""Behind a slow actuator a tip-in's planned closing is longer
(:func:`ecu.planned_closing.plan_steps_for`, :func:`ecu.planned_closing.actuator_slow`,
``close_slow_excess_q12``, ``close_plan_slow_steps``, ``close_slow_q8``).

Behind a slow actuator the clutch torque follows the plan late and the P-term makes up for it
late, so the excess overshoots its plan: T130 in 1st gear behind 0.1 s humped 5.5 % against
4.8 % behind the nominal 20 ms. A plan long enough that its excess is a small share of the
engine torque's step overshoots less; a perturbed case may take 2.5 s to relock."""

from __future__ import annotations

import pytest

from ecu.calibration import calibrate
from ecu.planned_closing import (
    actuator_slow,
    closing_plan,
    plan_steps_for,
    planned_excess_unm,
    rise_steps,
    slow_share_q8,
)
from ecu.reference_phase import plan_periods, quick_actuator, slow_for_plan, slow_share
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
OFF = FF.with_changes(close_slow_excess_q12=0)
ENTRY = 21  # periods: the control phase's 0.2 s and the detection's period
STEP_UNM = 120 * 1_000_000  # T130's engine torque step, 10 -> 130 N m
NOMINAL = FF.close_plan_steps - ENTRY
LONGEST = FF.close_plan_slow_steps - ENTRY
SLOW = (2000, 20000)  # response sums (0.1 N): 0.1 of its error per period, a 0.1 s actuator
QUICK = (2000, 4000)  # 0.5: a 2 ms one seen through 10 ms of delay
CALIBRATED = 4096  # the applied friction factor (Q12) on the calibrated clutch
T130 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=1, torque_to_nm=130.0)


def _constant_excess_unm(plan: int, from_raw: int, gear: int) -> int:
    """The planned excess in the plan's constant-rate middle."""
    _, rate_q8 = closing_plan(FF.close_up_steps + 1, from_raw, plan, FF, FF.gear(gear))
    return planned_excess_unm(rate_q8, FF.gear(gear), FF)


def test_the_shipped_calibration_stretches_to_2_4_s_at_most_for_a_step_share_of_1_75_pct():
    assert FF.close_slow_excess_q12 == round(0.0175 * 4096)
    assert FF.close_plan_slow_steps * FF.task_period_us == 2_400_000
    assert FF.close_plan_slow_steps > FF.close_plan_steps
    assert FF.close_slow_q8 == round(256 * FF.task_period_us * 1e-6 / 0.040)


@pytest.mark.parametrize("moved, lag, slow", [
    (2000, 20000, True),  # 0.1 of its error per period: a 0.1 s actuator
    (2000, 8200, True),  # 0.244: 40 ms, below the servo's 50 ms gate
    (2000, 7800, False),  # 0.256: 39 ms
    (2000, 5100, False),  # 0.39: the nominal 20 ms actuator
    (FF.servo_evidence_raw - 1, 100000, False),  # not yet seen to move enough to tell
])
def test_an_actuator_is_slow_for_the_plan_once_seen_to_follow_under_t_over_40_ms(moved, lag, slow):
    assert actuator_slow(moved, lag, FF) is slow
    assert slow_for_plan(FF, moved * 0.1, lag * 0.1) is slow
    assert actuator_slow(moved, lag, FF.with_changes(close_slow_q8=0)) is False


@pytest.mark.parametrize("from_raw", [0, 300, 1300, 32767])
def test_an_actuator_that_follows_gets_the_nominal_plan_whatever_the_slip(from_raw):
    assert plan_steps_for(ENTRY, *QUICK, CALIBRATED, from_raw, STEP_UNM, FF.gear(1), FF) == NOMINAL
    assert plan_steps_for(ENTRY, *SLOW, CALIBRATED, from_raw, STEP_UNM, FF.gear(1), OFF) == NOMINAL


def test_a_slow_actuator_with_little_slip_keeps_the_nominal_plan():
    """Its nominal excess is within the share already: nothing to gain by waiting."""
    from_raw = 100  # 2.6 rad/s
    assert _constant_excess_unm(NOMINAL, from_raw, 1) * 4096 < STEP_UNM * FF.close_slow_excess_q12
    assert plan_steps_for(ENTRY, *SLOW, CALIBRATED, from_raw, STEP_UNM, FF.gear(1), FF) == NOMINAL


@pytest.mark.parametrize("gear", [1, 2, 3])
def test_a_slow_actuator_with_a_large_slip_gets_the_shortest_plan_within_the_share(gear):
    """24 rad/s of slip (900 LSB, about S1's) under T130's step: the plan is stretched until J
    times its rate is 1.75 % of the step, and one period less would ask for more."""
    cap_unm = STEP_UNM * FF.close_slow_excess_q12 / 4096
    plan = plan_steps_for(ENTRY, *SLOW, CALIBRATED, 900, STEP_UNM, FF.gear(gear), FF)
    assert NOMINAL < plan < LONGEST
    assert _constant_excess_unm(plan, 900, gear) <= cap_unm * 1.005  # the rate's rounding
    assert _constant_excess_unm(plan - 1, 900, gear) > cap_unm


def test_a_slow_actuator_never_plans_past_the_longest_or_for_a_fall_in_torque():
    assert plan_steps_for(ENTRY, *SLOW, CALIBRATED, 32767, STEP_UNM, FF.gear(1), FF) == LONGEST
    assert plan_steps_for(ENTRY, *SLOW, CALIBRATED, 1300, 0, FF.gear(1), FF) == NOMINAL
    assert plan_steps_for(ENTRY, *SLOW, CALIBRATED, 1300, -STEP_UNM, FF.gear(1), FF) == NOMINAL
    least = rise_steps(FF.gear(1), FF) + FF.close_land_steps  # the gear's rise and landing
    late = FF.close_plan_slow_steps - least  # entered near the longest's end
    assert plan_steps_for(late, *SLOW, CALIBRATED, 1300, STEP_UNM, FF.gear(1), FF) == least


@pytest.mark.parametrize("from_raw", [100, 600, 1300, 2000, 32767])
@pytest.mark.parametrize("gear", [1, 3])
def test_the_float_twin_plans_the_same_length_within_a_period(from_raw, gear):
    assert not quick_actuator(FF, SLOW[0] * 0.1, SLOW[1] * 0.1)
    j_share, up_share = FF.gear(gear).close_j_q8 / 256, FF.gear(gear).close_up_q8 / 256
    want = plan_steps_for(ENTRY, *SLOW, CALIBRATED, from_raw, STEP_UNM, FF.gear(gear), FF)
    assert abs(plan_periods(FF, ENTRY, float(from_raw), STEP_UNM * 1e-6, j_share, True,
                            up_share=up_share) - want) <= 1
    assert plan_periods(FF, ENTRY, float(from_raw), STEP_UNM * 1e-6, j_share) == NOMINAL
    assert plan_periods(FF, ENTRY, float(from_raw), 0.0, j_share, True) == NOMINAL


def test_behind_a_tenth_of_a_second_t130_in_first_gear_humps_less_and_relocks_by_2_5_s():
    """Measured: hump 2.80 % against 4.74 % on the nominal plan, relock 2.25 s against
    1.43 s; the slip energy is the cost, 4.19 kJ against 2.68 kJ."""
    slow, nominal = (trace_kpis(run(T130, cal, actuator_tau_s=0.1)) for cal in (FF, OFF))
    assert nominal["hump_pct"] > 4.5 > 3.5 > slow["hump_pct"]
    assert nominal["relock_s"] < 1.5 < slow["relock_s"] < 2.5
    assert slow["slip_energy_j"] > nominal["slip_energy_j"]


def test_behind_the_nominal_actuator_the_plan_and_the_run_are_unchanged():
    """The nominal 20 ms actuator is not slow: the same run to the bit."""
    on, off = (run(T130, cal) for cal in (FF, OFF))
    assert (on["clutch_torque_nm"] == off["clutch_torque_nm"]).all()
    assert trace_kpis(on)["relock_s"] <= 1.5


def test_the_shipped_calibration_grades_the_longer_plan_from_t_over_29_ms():
    assert FF.close_slow_from_q8 == round(256 * FF.task_period_us * 1e-6 / 0.029)


@pytest.mark.parametrize("lag, low, high", [
    (20000, 256, 256),  # 0.1 of its error per period: slow, all of it
    (8200, 256, 256),  # 0.244: 40 ms, at the gate
    (6667, 118, 120),  # 0.30: the nominal actuator behind 10 ms of delay, nearly half
    (5950, 20, 40),  # 0.336: ... behind 5 ms, a ninth
    (5100, 0, 0),  # 0.39: the nominal actuator, none
])
def test_between_the_nominal_actuator_and_a_slow_one_the_plan_is_graded(lag, low, high):
    got = slow_share_q8(2000, lag, FF)
    assert low <= got <= high
    assert abs(slow_share(FF, 200.0, lag * 0.1) * 256 - got) <= 1
    assert slow_share_q8(FF.servo_evidence_raw - 1, lag, FF) == 0  # not known yet


def test_the_graded_plan_grows_a_period_at_a_time_as_the_actuator_slows():
    plans = [plan_steps_for(ENTRY, 2000, lag, CALIBRATED, 900, STEP_UNM, FF.gear(1), FF)
             for lag in range(5800, 8300, 20)]
    assert plans[0] == NOMINAL and plans[-1] > NOMINAL + 20
    assert all(0 <= b - a <= 2 for a, b in zip(plans, plans[1:], strict=False))


def test_behind_10_ms_of_delay_t50_in_first_gear_takes_part_of_the_longer_plan():
    """Measured on T50 in 1st gear behind the nominal actuator and 10 ms of delay: hump 4.49 %
    against 5.21 % on the nominal plan, relock 1.66 s against 1.45 s."""
    t50 = T130.with_overrides(torque_to_nm=50.0)
    graded, nominal = (trace_kpis(run(t50, cal, input_delay_s=0.01)) for cal in (FF, OFF))
    assert nominal["hump_pct"] > 5.0 > 4.8 > graded["hump_pct"]
    assert nominal["relock_s"] < graded["relock_s"] < 2.0


def test_behind_40_ms_below_the_servos_gate_t50_takes_the_longer_plan():
    """Measured on T50 in 1st gear behind a 40 ms actuator: hump 4.28 % against 6.41 %,
    relock 2.31 s against 1.43 s. The servo's gate (50 ms) leaves it out."""
    t50 = T130.with_overrides(torque_to_nm=50.0)
    slow, nominal = (trace_kpis(run(t50, cal, actuator_tau_s=0.04)) for cal in (FF, OFF))
    assert nominal["hump_pct"] > 5.5 > 4.5 > slow["hump_pct"]
    assert slow["relock_s"] < 2.5
