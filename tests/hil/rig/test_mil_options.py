"""The in-process loop's variations of the car and the loop: an input delay the ECU sees
exactly, a heavier car that accelerates less, softer tyres that slip more. (The Monte Carlo
study draws these; the ECU keeps its nominal calibration.)"""

import math

import numpy as np
import pytest

from ecu.calibration import calibrate
from hil.errors import UsageError
from hil.params import parse_params
from hil.rig import RigError, run_rig
from hil.rig.mil import run
from hil.spec import BusSpec, RunSpec
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

CAL = calibrate(vehicle_data(default_params()), 0.010)
RPM_LSB = 0.25


@pytest.mark.parametrize("delay_steps", [0, 3, 5, 10, 20])
def test_a_delayed_ecu_sees_exactly_what_the_sensors_read_that_long_ago(delay_steps):
    log = []
    trace = run(load_scenario("tip-in"), CAL, ecu_log=log, input_delay_s=delay_steps * 1e-3)
    we = np.asarray(trace["omega_e_rad_s"])  # row r: the state after plant step r + 1
    raw = [x.engine_speed_raw for x, _ in log]
    for k in range(3, len(log)):
        assert raw[k] == round(we[10 * k - 1 - delay_steps] * 60 / (2 * math.pi) / RPM_LSB), k


def test_a_delay_must_be_a_whole_number_of_plant_steps():
    with pytest.raises(ValueError, match="input_delay_s 0.0005: expected a multiple"):
        run(load_scenario("tip-in"), CAL, input_delay_s=0.0005)


def test_a_heavier_car_accelerates_less_for_the_same_torque():
    steady = {}
    for mass in (1400.0, 1850.0):
        trace = run(load_scenario("tip-in"), None, mass_kg=mass)
        steady[mass] = float(np.mean(np.asarray(trace["accel_m_s2"])[-500:]))
    # a = (F_drive - resistance) / m_eff: clearly less, by less than the mass ratio (the
    # rotating inertias do not change)
    assert steady[1850.0] < 0.9 * steady[1400.0]
    assert steady[1850.0] > steady[1400.0] * 1400.0 / 1850.0 * 0.9


def test_softer_tyres_slip_more_for_the_same_traction():
    slip = {}
    for scale in (1.0, 0.6):
        trace = run(load_scenario("tip-in"), None, tyre_stiffness_scale=scale)
        vw = np.asarray(trace["omega_w_rad_s"])[-500:] * default_params().wheel_radius_m
        v = np.asarray(trace["v_m_s"])[-500:]
        slip[scale] = float(np.mean((vw - v) / v))
    assert slip[0.6] > 1.5 * slip[1.0] > 0


def test_the_rig_refuses_an_input_delay_of_its_own():
    with pytest.raises(RigError, match="input_delay_s: expected --mil"):
        run_rig(RunSpec(load_scenario("tip-in"), CAL, "lockstep", {"input_delay_s": 0.01},
                        BusSpec("virtual")))


def test_the_new_parameters_are_range_checked_by_name():
    assert parse_params(["mass_kg=1850", "tyre_stiffness_scale=0.8",
                         "input_delay_s=0.01"])[1] == {
        "mass_kg": 1850.0, "tyre_stiffness_scale": 0.8, "input_delay_s": 0.01}
    with pytest.raises(UsageError, match="mass_kg"):
        parse_params(["mass_kg=100"])
