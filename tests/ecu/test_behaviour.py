"""What the ECU must do through a whole event, checked on the in-process loop (the real
plant, the integer core, no bus): intervene, close the slip, ramp the clamp back to full and
only then go idle, in both gain forms and every scenario; and estimate the acceleration it
controls to. These are the paths the step-by-step tests do not reach."""

import pytest

from ecu.calibration import calibrate
from ecu.modes import IDLE, REENGAGE, TIP_IN, TIP_IN_BACKLASH, TIP_OUT
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

VEHICLE = vehicle_data(default_params())
EVENT_MODE = {"tip-in": TIP_IN, "tip-in-backlash": TIP_IN_BACKLASH, "tip-out": TIP_OUT}


def ecu_log(scenario, **cal_options):
    cal = calibrate(VEHICLE, **cal_options)
    log = []
    run(load_scenario(scenario), cal, ecu_log=log)
    return cal, [out for _, out in log]


# Function scope on purpose: mutmut picks the tests to run against a mutant by the functions
# each test calls, so a module-scoped run would credit only the first test that used it.
@pytest.fixture(params=[("tip-in", "after"), ("tip-in-backlash", "after"),
                                        ("tip-out", "after"), ("tip-in", "inside")],
                ids=lambda p: f"{p[0]}-{p[1]}")
def event(request):
    scenario, form = request.param
    cal, outs = ecu_log(scenario, gain_form=form)
    return scenario, cal, outs


def test_one_event_idle_control_reengage_idle(event):
    scenario, _, outs = event
    seq = [o.mode for i, o in enumerate(outs) if i == 0 or outs[i - 1].mode != o.mode]
    assert seq == [IDLE, EVENT_MODE[scenario], REENGAGE, IDLE]


def test_the_clamp_drops_only_in_the_event_and_is_full_whenever_idle(event):
    _, cal, outs = event
    assert min(o.clamp_force_req_raw for o in outs) < cal.clamp_max_raw // 2
    assert all(o.clamp_force_req_raw == cal.clamp_max_raw for o in outs if o.mode == IDLE)
    assert all(o.intervention == (o.clamp_force_req_raw < cal.clamp_max_raw) for o in outs)


def test_reengagement_closes_the_slip_before_the_clamp_returns(event):
    _, cal, outs = event
    end = max(i for i, o in enumerate(outs) if o.mode == REENGAGE) + 1  # first IDLE step
    assert outs[end].clamp_force_req_raw == cal.clamp_max_raw
    # the ramp back to full: the last steps of REENGAGE rise by exactly the ramp rate
    k = end
    while outs[k].clamp_force_req_raw - outs[k - 1].clamp_force_req_raw == cal.clamp_ramp_raw \
            or k == end:
        k -= 1
    ramp_from = k  # the last step before the ramp
    assert end - ramp_from >= 2
    assert all(0 < outs[j].clamp_force_req_raw - outs[j - 1].clamp_force_req_raw
               <= cal.clamp_ramp_raw for j in range(ramp_from + 1, end + 1))
    # and it began only with the slip inside the lock band for the confirmation time (or
    # with the I-law itself at full clamp: nothing left to close)
    held = outs[ramp_from - cal.lock_confirm_steps + 1: ramp_from + 1]
    assert all(abs(o.slip_raw) <= cal.lock_slip_raw for o in held) or \
        outs[ramp_from].clamp_force_req_raw >= cal.clamp_max_raw - cal.clamp_ramp_raw


def test_relock_within_the_stated_time(event):
    _, cal, outs = event
    reeng = [i for i, o in enumerate(outs) if o.mode == REENGAGE]
    assert len(reeng) * cal.task_period_us * 1e-6 <= 3.5


def test_the_estimate_matches_the_measured_acceleration_when_steady(event):
    """Locked and steady at the end: the desired acceleration (Eq. 33, from engine and load
    torque) is the one the car has, to 0.1 rad/s^2 (100 LSB)."""
    _, _, outs = event
    last = outs[-1]
    assert abs(last.accel_desired_raw - last.accel_measured_raw) <= 100
    assert last.accel_desired_raw != 0


def test_the_gain_programme_rises_during_a_tip_in():
    cal, outs = ecu_log("tip-in")
    gains = [o.gain_raw for o in outs if o.mode == TIP_IN]
    assert gains[-1] > gains[0] and gains == sorted(gains)


def test_constant_gains_stay_constant():
    cal, outs = ecu_log("tip-in", schedule="constant")
    assert {o.gain_raw for o in outs if o.mode == TIP_IN} == {cal.gain_tip_in}


def test_tip_out_is_detected_as_fast_as_a_tip_in():
    """Detection is symmetric: the same debounce for a press and a release."""
    def first_event(scenario):
        _, outs = ecu_log(scenario)
        sc = load_scenario(scenario)
        k = next(i for i, o in enumerate(outs) if o.mode not in (IDLE,))
        return k - int(round(sc.event_s / 0.010))

    assert first_event("tip-out") == first_event("tip-in")
