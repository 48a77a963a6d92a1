"""The C core is the Python core's bit-exact twin: the same state, field for field, and the
same outputs on every step of every event (S1, S2, S3 in every gear, every law, schedule and
gain form, the clamp-force servo, at 10 and 5 ms), and on random traces of raw inputs and
validity flags that reach the saturating corners. Any difference is a bug in one of them."""

import os
from dataclasses import fields

import pytest
from c_helpers import (
    SCENARIOS,
    VEHICLE,
    calibrations,
    event_inputs,
    first_difference,
    needs_c,
    python_run,
)
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from ecu import ccore
from ecu.calibration import LIMITS, Calibration, GearCal, calibrate
from ecu.core import EcuInputs, EcuOutputs, EcuState, initial_state

pytestmark = needs_c
CALS = calibrations()


def c_run(cal, inputs):
    core = ccore.CCore(cal)
    rows = []
    for x in inputs:
        out = core.step(x)
        rows.append((core.state, out))
    return rows


def test_the_c_structs_hold_exactly_the_python_fields():
    ffi = ccore.load().ffi

    def names(ctype):
        return [n for n, _ in ffi.typeof(ctype).fields]

    cal_fields = [f.name for f in fields(Calibration) if f.name not in ("gears", "vehicle")]
    assert [n for n in names("ecu_cal_t") if n not in ("gears", "n_gears")] == cal_fields
    assert names("ecu_gear_cal_t") == [f.name for f in fields(GearCal)]
    assert names("ecu_inputs_t") == [f.name for f in fields(EcuInputs)]
    assert names("ecu_outputs_t") == list(EcuOutputs._fields)
    hist_lengths = {"n_wheel", "n_pedal", "n_torque"}
    assert [n for n in names("ecu_state_t") if n not in hist_lengths] == list(EcuState._fields)


@pytest.mark.parametrize("cal_name", sorted(CALS))
def test_power_up_state_is_the_same(cal_name):
    cal = CALS[cal_name]
    assert ccore.CCore(cal).state == initial_state(cal)


@pytest.mark.parametrize("cal_name", sorted(CALS))
@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("gear", [1, 2, 3])
def test_every_step_of_every_event_is_identical(cal_name, scenario, gear):
    cal = CALS[cal_name]
    inputs = event_inputs(cal_name, scenario, gear)
    py = python_run(cal, inputs)
    assert {o.mode for _, o in py} >= {1, 5}, "the event ran (IDLE and REENGAGE)"
    assert first_difference(py, c_run(cal, inputs)) == ""


def test_the_stateless_step_matches_too():
    """``ecu.ccore.step`` (state converted both ways) is ``ecu.core.step``."""
    cal = CALS["feedforward-10ms"]
    inputs = event_inputs("feedforward-10ms", "tip-in", 1)
    st = initial_state(cal)
    for x, (want_st, want_out) in zip(inputs, python_run(cal, inputs), strict=True):
        st, out = ccore.step(st, x, cal)
        assert (st, out) == (want_st, want_out)


# -- random traces: raw values over (and beyond) their signals' ranges, validity toggling,
# calibrations at the corners of their limits

raw = st.builds(
    EcuInputs,
    pedal_raw=st.one_of(st.integers(0, 255), st.sampled_from([-1, 256, 2**31 - 1])),
    engine_speed_raw=st.integers(0, 65535), engine_torque_raw=st.integers(-5, 4200),
    wheel_fl_raw=st.integers(0, 65535), wheel_fr_raw=st.integers(0, 65535),
    trans_speed_raw=st.integers(0, 65535), gear_raw=st.integers(0, 15),
    grade_raw=st.integers(-32768, 32767), clamp_actual_raw=st.integers(0, 65535),
    actuator_status_raw=st.integers(0, 3),
    pedal_ok=st.booleans(), engine_ok=st.booleans(), wheels_ok=st.booleans(),
    trans_ok=st.booleans(), grade_ok=st.booleans(), actuator_ok=st.booleans())


def _drive(x: EcuInputs, pedal: int, torque: int) -> EcuInputs:
    """Plausible driving: valid inputs and a pedal the engine torque follows (events)."""
    return EcuInputs(pedal, x.engine_speed_raw, torque, x.wheel_fl_raw, x.wheel_fr_raw,
                     x.trans_speed_raw, 1 + x.gear_raw % 3, x.grade_raw, x.clamp_actual_raw)


pedal_steps = st.lists(st.tuples(st.integers(0, 255), st.integers(0, 4095), raw),
                       min_size=1, max_size=60)
traces = st.one_of(
    st.lists(raw, min_size=1, max_size=80),
    pedal_steps.map(lambda rows: [_drive(x, p, t) for p, t, x in rows]),
)
corner = st.sampled_from
cal_corners = st.fixed_dictionaries({
    "base": st.sampled_from(sorted(CALS)),
    "gain": st.sampled_from([0, 1, 155, 2500, LIMITS["gain_tip_in"][1]]),
    "gain_max": st.sampled_from([0, 5000, LIMITS["gain_max"][1]]),
    "scale": st.sampled_from([0, 256, 4096]),
    "slip_kp": st.sampled_from([0, 10_653, LIMITS["slip_kp_unm"][1]]),
    "offset": st.sampled_from([2_000_000, LIMITS["idle_offset_unm"][1]]),
    "servo": st.sampled_from([0, 192, LIMITS["actuator_kf_q8"][1]]),
    "gate": st.sampled_from([0, 51, 128, LIMITS["servo_gate_q8"][1]]),
    "evidence": st.sampled_from([0, 1000, LIMITS["servo_evidence_raw"][1]]),
})


def corner_calibration(c) -> Calibration:
    base = CALS[c["base"]]
    gears = tuple(GearCal(**{**{f.name: getattr(g, f.name) for f in fields(g)},
                             "gain_scale_q8": c["scale"]}) for g in base.gears)
    changes = dict(gain_tip_in=c["gain"], gain_backlash=c["gain"], gain_tip_out=c["gain"],
                   gain_max=c["gain_max"], slip_kp_unm=c["slip_kp"], gears=gears,
                   actuator_kf_q8=c["servo"], servo_gate_q8=c["gate"],
                   servo_evidence_raw=c["evidence"])
    if base.idle_margin_q8:
        changes["idle_offset_unm"] = c["offset"]
    return base.with_changes(**changes)


#: random traces per run: 1500 in the suite (~7 s); ANTISHUFFLE_B2B_EXAMPLES=100000 for the
#: full run (make ccore-b2b, ~10 min)
EXAMPLES = int(os.environ.get("ANTISHUFFLE_B2B_EXAMPLES", "1500"))


@seed(20261216)
@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(c=cal_corners, trace=traces)
def test_random_traces_are_identical(c, trace):
    cal = corner_calibration(c)
    assert first_difference(python_run(cal, trace), c_run(cal, trace)) == ""


def test_a_calibration_the_c_histories_cannot_hold_is_refused():
    cal = calibrate(VEHICLE)
    object.__setattr__(cal, "accel_window_steps", 60)  # past the limits, past ECU_HIST_MAX
    with pytest.raises(ValueError, match="histories"):
        ccore.CCore(cal)
