"""Behind an actuator quicker than the nominal one the planned closing's P-term goes through
the lag that adds up with the actuator's to the nominal one's
(:func:`ecu.planned_closing.behind_torque_unm`, :func:`ecu.planned_closing.quick_lag_q8`,
``close_kp_quick_unm``, ``close_quick_lag_q8``).

The nominal 20 ms actuator's lag keeps the driveline's mode out of the P-term's loop. Behind
a 2 ms one the same gain rang it (S1: a 23 % first peak), and half the gain let the slip lag
its plan, so it humped more (4.9 % against 4.2 % behind 20 ms). Graded with the actuator's
response: lagged only behind a quick one (a gate), 7-9 ms actuators behind 10 ms of delay,
at the gate, rang."""

from __future__ import annotations

import math

import pytest

from ecu.calibration import calibrate
from ecu.limits import TC_MAX_UNM
from ecu.planned_closing import actuator_quick, behind_torque_unm, quick_lag_q8
from ecu.reference_phase import behind_torque, quick_lag
from hil.analysis.kpi import trace_kpis
from hil.params import parse_params, scenario_with
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
UNLAGGED = FF.with_changes(close_quick_lag_q8=0)
HALF_GAIN = UNLAGGED.with_changes(close_kp_quick_unm=FF.close_kp_unm // 2)  # the old law
S1 = load_scenario("tip-in").with_overrides(duration_s=3.0)
PERIOD_S = FF.task_period_us * 1e-6
# response sums (0.1 N) of actuators following a share r of their error per period
TWO_MS = (20000, 20200)  # r = 0.99: a 2 ms actuator
NOMINAL = (20000, 50800)  # r = 0.394: the nominal 20 ms one, 1 - exp(-T / 20 ms)
SLOW = (20000, 200000)  # r = 0.1: a 0.1 s one


def test_the_shipped_calibration_lags_to_the_nominal_20_ms_at_about_the_nominal_gain():
    """The quick actuator's gain hand-swept (0.81 N m per rad/s), the nominal one tuned (hil
    tune: 0.84)."""
    assert abs(FF.close_kp_quick_unm - FF.close_kp_unm) <= FF.close_kp_unm // 20
    assert FF.close_quick_lag_q8 == round(256 * (1 - math.exp(-PERIOD_S / 0.020)))


@pytest.mark.parametrize("response", [NOMINAL, SLOW, (FF.servo_evidence_raw - 1, 1)])
def test_behind_the_nominal_actuator_or_a_slower_or_an_unknown_one_there_is_no_lag(response):
    assert quick_lag_q8(*response, FF) == 256
    assert behind_torque_unm(5_000_000, 40, *response, FF) == 40 * FF.close_kp_unm


def test_behind_a_2_ms_actuator_the_lag_is_about_the_nominal_actuators():
    assert abs(quick_lag_q8(*TWO_MS, FF) - FF.close_quick_lag_q8) <= 2
    assert quick_lag_q8(*TWO_MS, UNLAGGED) == 256


def test_the_lag_grows_with_the_actuators_speed_with_no_step_at_the_quick_gate():
    shares, quick = [], []
    for lag in range(50800, 20000, -200):  # r from the nominal 0.39 to 1
        shares.append(quick_lag_q8(20000, lag, FF))
        quick.append(actuator_quick(20000, lag, FF))
    assert shares[0] == 256 and shares[-1] < 110
    assert all(0 <= a - b <= 4 for a, b in zip(shares, shares[1:], strict=False))
    assert quick[0] is False and quick[-1] is True  # the gate is crossed on the way


def test_behind_a_2_ms_actuator_a_step_is_followed_as_through_a_first_order_lag():
    share = quick_lag_q8(*TWO_MS, FF) / 256
    target = 40 * FF.close_kp_quick_unm
    p, seen = 0, []
    for _ in range(12):
        p = behind_torque_unm(p, 40, *TWO_MS, FF)
        seen.append(p)
    assert all(0 < a < b <= target for a, b in zip(seen, seen[1:], strict=False))
    for n, got in enumerate(seen, start=1):  # the rounding of each period's step, at most
        assert abs(got - target * (1 - (1 - share) ** n)) <= n
    assert seen[1] / target == pytest.approx(1 - math.exp(-1), abs=0.01)  # 2 periods: 20 ms


def test_without_a_lag_or_beyond_int32_the_p_term_is_the_gain_clamped():
    assert behind_torque_unm(0, 40, *TWO_MS, UNLAGGED) == 40 * FF.close_kp_quick_unm
    big = FF.with_changes(close_kp_quick_unm=1_000_000, close_quick_lag_q8=0)
    assert behind_torque_unm(0, 32767, *TWO_MS, big) == TC_MAX_UNM
    assert behind_torque_unm(0, -32767, *TWO_MS, big) == -TC_MAX_UNM


@pytest.mark.parametrize("response", [TWO_MS, (20000, 42000), NOMINAL])
def test_the_float_twin_follows_the_same_lag(response):
    sums_n = (response[0] * 0.1, response[1] * 0.1)
    assert abs(quick_lag(FF, *sums_n) * 256 - quick_lag_q8(*response, FF)) <= 1
    p_int, p_float = 0, 0.0
    for behind in (10, 40, 40, -25, -25, 0, 7, 300):
        p_int = behind_torque_unm(p_int, behind, *response, FF)
        p_float = behind_torque(FF, p_float, behind, sums_n)
        assert abs(p_int * 1e-6 - p_float) < 0.02 * abs(p_float) + 1e-4  # the share's rounding


def test_behind_a_2_ms_actuator_s1_humps_as_behind_the_nominal_one_and_does_not_ring():
    """Measured: hump 4.22 % lagged, 4.77 % at half the gain; unlagged at the full gain it
    rings, 22.6 % over the final value at 0.41 s, in the closing (matrix v6: the hump's,
    21.4 %). The lagged first peak is 3.7 % at 0.18 s."""
    lagged, half, ringing = (trace_kpis(run(S1, cal, actuator_tau_s=0.002))
                             for cal in (FF, HALF_GAIN, UNLAGGED))
    assert lagged["hump_pct"] < 4.6 < half["hump_pct"]
    assert lagged["shunt_pct"] < 4.0 and ringing["hump_pct"] > 15.0
    assert lagged["relock_s"] < 1.6


def test_at_the_quick_gate_behind_10_ms_of_delay_the_driveline_does_not_ring():
    """The Monte Carlo's car (run 7083 of `hil montecarlo tip-in --n 10000`): a 7.8 ms
    actuator behind 10 ms of delay follows 0.47 of its error per period, at the gate. With
    the lag only behind a quick actuator S1 overshot 30.7 % there; graded, 6.98 %."""
    scen, model, _ = parse_params(["actuator_tau_s=0.00783", "grade_rad=0.00197",
                                   "input_delay_s=0.01", "mass_kg=1560.7", "mu_scale=0.9468",
                                   "tyre_stiffness_scale=1.192"])
    kpis = trace_kpis(run(scenario_with("tip-in", scen), FF, **model))
    assert kpis["overshoot_pct"] < 10.0 and kpis["hump_pct"] < 5.0


def test_behind_the_nominal_actuator_the_lag_changes_nothing():
    on, off = (run(S1, cal) for cal in (FF, UNLAGGED))
    assert (on["clutch_torque_nm"] == off["clutch_torque_nm"]).all()
