"""Behind a slow actuator the planned closing's P-gain is ``close_slow_kp_cut_q8`` lower, by
the actuator's slow share (:func:`ecu.planned_closing.behind_torque_unm`,
:func:`ecu.planned_closing.slow_share_q8`).

Why: through a slow actuator's lag and its delay the full gain rang the transmission side at
a quarter of the task rate, the clamp request swinging from period to period, while the
slip closed: over the car's tolerances, humps of 13-18 % in about 0.5 % of the tip-ins."""

from __future__ import annotations

import pytest

from ecu.calibration import calibrate
from ecu.planned_closing import behind_torque_unm, slow_share_q8
from ecu.reference_phase import behind_torque
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
UNCUT = FF.with_changes(close_slow_kp_cut_q8=0)
SLOW = (2000, 20000)  # response sums (0.1 N): 0.1 of its error per period, a 0.1 s actuator
NOMINAL = (2000, 5100)  # 0.39: the nominal 20 ms actuator
BETWEEN = (2000, 6300)  # 0.32: the nominal one behind about 10 ms of delay
BEHIND_RAW = 400  # slip LSB behind the plan: 100 rpm
#: hil montecarlo tip-in --n 10000 --seed 1, run 5789: a 41 ms actuator behind 10 ms of delay
#: on a clutch 12 % stronger than calibrated, a heavy car
RINGING_CAR = dict(actuator_tau_s=0.0413, input_delay_s=0.010, mu_scale=1.12,
                   mass_kg=1802.0, tyre_stiffness_scale=0.988)
RINGING_ROAD = load_scenario("tip-in").with_overrides(grade_rad=0.0038)


def _p_unm(cal, response: tuple[int, int]) -> int:
    return behind_torque_unm(0, BEHIND_RAW, *response, cal)


def test_the_shipped_calibration_cuts_a_slow_actuators_gain_by_a_fifth():
    assert FF.close_slow_kp_cut_q8 == round(0.20 * 256)


def test_behind_a_slow_actuator_the_gain_is_cut_by_its_share_and_not_behind_the_nominal_one():
    full = BEHIND_RAW * FF.close_kp_unm
    assert slow_share_q8(*SLOW, FF) == 256
    kp_cut = FF.close_kp_unm - (FF.close_kp_unm * FF.close_slow_kp_cut_q8 >> 8)
    assert _p_unm(FF, SLOW) == BEHIND_RAW * kp_cut
    assert slow_share_q8(*NOMINAL, FF) == 0
    assert _p_unm(FF, NOMINAL) == full
    assert 0 < slow_share_q8(*BETWEEN, FF) < 256
    assert _p_unm(FF, SLOW) < _p_unm(FF, BETWEEN) < full
    assert _p_unm(UNCUT, SLOW) == full


@pytest.mark.parametrize("response", [SLOW, BETWEEN, NOMINAL])
def test_the_float_twin_cuts_the_same_gain(response):
    as_n = (response[0] / 10.0, response[1] / 10.0)
    twin_nm = behind_torque(FF, 0.0, float(BEHIND_RAW), as_n)
    assert twin_nm == pytest.approx(_p_unm(FF, response) * 1e-6, rel=0.01)


def test_a_slow_actuator_behind_a_delay_on_a_strong_clutch_no_longer_rings_the_closing():
    """Measured on run 5789's car: hump 19.3 % on the full gain, 3.0 % cut; the first peak
    (before the plan) is the same."""
    cut, full = (trace_kpis(run(RINGING_ROAD, cal, **RINGING_CAR)) for cal in (FF, UNCUT))
    assert full["hump_pct"] > 12.0
    assert cut["hump_pct"] < 5.0
    assert cut["shunt_pct"] == pytest.approx(full["shunt_pct"], abs=0.05)
