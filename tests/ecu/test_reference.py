"""The integer core implements the design: back-to-back with the float twin
(:mod:`ecu.reference`) on the inputs of real closed-loop runs, with and without invalid inputs,
on a level road and on a grade. Identical modes every period; every reported quantity within
its quantisation."""

from dataclasses import replace
from functools import cache

import pytest

from ecu.calibration import calibrate
from ecu.core import initial_state, step
from ecu.modes import IDLE, REENGAGE
from ecu.reference import ReferenceEcu
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

VEHICLE = vehicle_data(default_params())
POWER_UP_STEPS = 64  # the ECU's own power-up before the MIL log starts

#: worst differences the fixed-point quantisation allows (measured worst in brackets)
CLAMP_LSB = 30  # 0.1 N  [20.1: S2, gain programme, gain inside the integrator]
TORQUE_LSB = 15  # 0.01 N m  [10.0, the same run]
ACCEL_LSB = 1  # 1e-3 rad/s^2  [0.92]


@cache  # the comparisons still run the core in every test (mutmut selects tests by that)
def closed_loop(scenario, schedule="paper", form="after", law="paper", gear=1):
    """The calibration, and the ECU's inputs period by period of a MIL run with the modes it
    produced."""
    cal = calibrate(VEHICLE, 0.010, schedule=schedule, gain_form=form, law=law)
    log = []
    run(load_scenario(scenario).with_overrides(gear=gear), cal, ecu_log=log)
    xs = [x for x, _ in log]
    return (cal, [xs[0]] * POWER_UP_STEPS + xs,
            [IDLE] * POWER_UP_STEPS + [o.mode for _, o in log])


def assert_back_to_back(cal, inputs):
    st, ref = initial_state(cal), ReferenceEcu(cal)
    for k, x in enumerate(inputs):
        st, out = step(st, x, cal)
        r = ref.step(x)
        where = f"period {k}"
        assert out.mode == r.mode, where
        assert abs(out.clamp_force_req_raw - r.clamp_n * 10) <= CLAMP_LSB, where
        assert out.gain_raw == round(r.gain * 10), where
        assert abs(out.clutch_torque_cmd_raw - r.torque_nm * 100) <= TORQUE_LSB, where
        assert abs(out.accel_desired_raw - r.accel_desired * 1000) <= ACCEL_LSB, where
        assert abs(out.accel_measured_raw - r.accel_measured * 1000) <= ACCEL_LSB, where
        assert out.slip_raw == r.slip_raw, where
        assert out.intervention == (out.clamp_force_req_raw < cal.clamp_max_raw
                                    and out.mode != IDLE), where


SCENARIOS = ["tip-in", "tip-in-backlash", "tip-out"]


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("schedule", ["constant", "paper"])
@pytest.mark.parametrize("form", ["after", "inside"])
def test_every_period_of_a_closed_loop_event(scenario, schedule, form):
    cal, inputs, modes = closed_loop(scenario, schedule, form)
    assert REENGAGE in modes  # the run goes through a whole event
    assert_back_to_back(cal, inputs)


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("gear", [1, 3])
@pytest.mark.parametrize("form", ["after", "inside"])
def test_every_period_of_a_feedforward_law_event(scenario, gear, form):
    cal, inputs, modes = closed_loop(scenario, "constant", form, "feedforward", gear)
    assert REENGAGE in modes
    assert_back_to_back(cal, inputs)


FLAGS = ["pedal_ok", "engine_ok", "wheels_ok", "trans_ok", "grade_ok"]


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("phase", ["idle", "control", "reengage"])
def test_invalid_inputs_in_every_phase(scenario, phase):
    """Four invalid periods of each input, before the event, in the I-law and in the
    re-engagement: FAULT, the clamp ramp back and the recovery agree period by period (on a
    2 % grade, so that an invalid gradient, read as level road, changes the estimate)."""
    cal, inputs, modes = closed_loop(scenario)
    event = next(i for i, m in enumerate(modes) if m != IDLE)
    at = {"idle": event - 30, "control": event + 3,
          "reengage": modes.index(REENGAGE) + 2}[phase]
    for flag in FLAGS:
        faulty = [replace(x, grade_raw=200, **({flag: False} if at <= k < at + 4 else {}))
                  for k, x in enumerate(inputs)]
        assert_back_to_back(cal, faulty)


@pytest.mark.parametrize("grade_raw", [-500, 500])  # +-5 % (1e-4 rad)
def test_on_a_grade(grade_raw):
    cal, inputs, _ = closed_loop("tip-in")
    assert_back_to_back(cal, [replace(x, grade_raw=grade_raw) for x in inputs])
