"""What the ECU reports and how it reads its raw inputs: each invalid input sets its own fault
bit and no other; raw values are read over the DBC signal's whole range, and a value beyond it
(which no frame can carry, but a caller of the core can pass) reads as the range's limit."""

from dataclasses import replace

import pytest

from ecu.core import EcuInputs, initial_state, step
from ecu.modes import FAULT, IDLE

# 1500 rpm in 1st gear, 10 Nm, pedal 12.4 %, steady
BASE = EcuInputs(pedal_raw=31, engine_speed_raw=6000, engine_torque_raw=1100,
                 wheel_fl_raw=4841, wheel_fr_raw=4841, trans_speed_raw=6000, gear_raw=1,
                 grade_raw=100)


def settle(cal, steps=20):
    st, out = initial_state(cal), None
    for _ in range(steps):
        st, out = step(st, BASE, cal)
    return st, out

FAULT_BITS = {
    "pedal_ok": "fault_pedal", "engine_ok": "fault_engine", "wheels_ok": "fault_wheel_speed",
    "trans_ok": "fault_transmission", "grade_ok": "fault_gradient",
    "actuator_ok": "fault_actuator",
}


@pytest.mark.parametrize("flag", sorted(FAULT_BITS))
def test_each_invalid_input_sets_its_own_fault_bit_only(cal, flag):
    st, out = settle(cal)
    assert all(getattr(out, bit) == 0 for bit in FAULT_BITS.values())
    _, out = step(st, replace(BASE, **{flag: False}), cal)
    assert {bit: getattr(out, bit) for bit in FAULT_BITS.values()} == {
        bit: int(bit == FAULT_BITS[flag]) for bit in FAULT_BITS.values()}


def test_a_valid_frame_with_an_actuator_error_status_is_an_actuator_fault(cal):
    st, _ = settle(cal)
    _, out = step(st, replace(BASE, actuator_status_raw=1), cal)
    assert out.fault_actuator == 1 and out.mode == IDLE
    _, out = step(st, replace(BASE, actuator_status_raw=0), cal)
    assert out.fault_actuator == 0


def test_only_the_four_control_inputs_put_the_ecu_in_fault(cal):
    st, _ = settle(cal)
    for flag in FAULT_BITS:
        _, out = step(st, replace(BASE, **{flag: False}), cal)
        assert (out.mode == FAULT) == (flag in ("pedal_ok", "engine_ok", "wheels_ok",
                                                "trans_ok")), flag


@pytest.mark.parametrize(("engine", "trans"), [(0, 0), (100, 0), (0, 100), (65535, 0),
                                               (0, 65535), (65535, 65535)])
def test_slip_is_engine_minus_input_speed_over_the_whole_range(cal, engine, trans):
    st, _ = settle(cal)
    _, out = step(st, replace(BASE, engine_speed_raw=engine, trans_speed_raw=trans), cal)
    assert out.slip_raw == max(-32767, min(32767, engine - trans))


# every raw input, its DBC range, and a value either side of it
RANGES = {
    "pedal_raw": (0, 255), "engine_speed_raw": (0, 65535), "engine_torque_raw": (0, 4095),
    "wheel_fl_raw": (0, 65535), "wheel_fr_raw": (0, 65535), "trans_speed_raw": (0, 65535),
    "grade_raw": (-32767, 32767),
}


#: the other speed beside each speed limit, so that the slip does not saturate instead
BESIDE = {("engine_speed_raw", 0): {"trans_speed_raw": 0},
          ("engine_speed_raw", 65535): {"trans_speed_raw": 65535},
          ("trans_speed_raw", 0): {"engine_speed_raw": 0},
          ("trans_speed_raw", 65535): {"engine_speed_raw": 65535}}


def run_from(cal, st, xs):
    outs = []
    for x in xs:
        st, out = step(st, x, cal)
        outs.append(out)
    return st, outs


@pytest.mark.parametrize("name", sorted(RANGES))
def test_a_value_beyond_the_range_reads_as_the_range_limit(cal, name):
    lo, hi = RANGES[name]
    st, _ = settle(cal)
    for limit, beyond in ((lo, lo - 1), (hi, hi + 1)):
        other = BESIDE.get((name, limit), {})
        a = run_from(cal, st, [replace(BASE, **{name: limit}, **other)] * 3)
        b = run_from(cal, st, [replace(BASE, **{name: beyond}, **other)] * 3)
        assert a == b, (name, beyond)


@pytest.mark.parametrize("name", sorted(set(RANGES) - {"grade_raw"}))  # 1e-4 rad: below the
def test_the_range_limits_themselves_are_read_as_they_are(cal, name):  # estimate's resolution
    """The limit and its neighbour inside the range are different readings: the saturation
    only removes values the signal cannot carry."""
    lo, hi = RANGES[name]
    st, _ = settle(cal)
    for limit, inside in ((lo, lo + 1), (hi, hi - 1)):
        other = BESIDE.get((name, limit), {})
        a = run_from(cal, st, [replace(BASE, **{name: limit}, **other)] * 6)
        b = run_from(cal, st, [replace(BASE, **{name: inside}, **other)] * 6)
        assert a != b, (name, limit)


def test_power_up_reports_full_clamp_no_intervention_and_no_faults(cal):
    st = initial_state(cal)
    assert st.mode != IDLE
    _, out = step(st, BASE, cal)
    assert out.clamp_force_req_raw == cal.clamp_max_raw and out.intervention == 0
    assert out.gain_raw == 0 and out.clutch_torque_cmd_raw == 0
    assert all(getattr(out, bit) == 0 for bit in FAULT_BITS.values())
