"""Property test: arbitrary in-range raw inputs, many cycles: every output stays in its DBC range
and every multiply the core makes fits its declared int64 intermediate."""

from contextlib import ExitStack
from unittest.mock import patch

from conftest import JETTA
from hypothesis import given, seed, settings
from hypothesis import strategies as st

import ecu.controller
import ecu.core
import ecu.fixed
import ecu.signals
from ecu.calibration import calibrate
from ecu.core import EcuInputs, initial_state, step
from ecu.fixed import INT32_MAX, INT32_MIN

CAL = calibrate(JETTA, 0.010, schedule="paper")

inputs = st.builds(
    EcuInputs,
    pedal_raw=st.integers(0, 255), engine_speed_raw=st.integers(0, 65535),
    engine_torque_raw=st.integers(0, 4095), wheel_fl_raw=st.integers(0, 65535),
    wheel_fr_raw=st.integers(0, 65535), trans_speed_raw=st.integers(0, 65535),
    gear_raw=st.integers(0, 15), grade_raw=st.integers(-32768, 32767),
    clamp_actual_raw=st.integers(0, 65535), actuator_status_raw=st.integers(0, 3),
    pedal_ok=st.booleans(), engine_ok=st.booleans(), wheels_ok=st.booleans(),
    trans_ok=st.booleans(), grade_ok=st.booleans(), actuator_ok=st.booleans())


def _recording(products):
    def mul(a, b, shift):
        products.append(abs(a * b))
        return _real(a, b, shift)
    return mul


_real = ecu.fixed.mul_shift_round


@seed(20261214)
@settings(max_examples=60, deadline=None)
@given(st.lists(inputs, min_size=50, max_size=300))
def test_outputs_in_range_and_intermediates_fit(trace):
    products = [0]
    with ExitStack() as stack:
        for module in (ecu.core, ecu.signals, ecu.controller):
            stack.enter_context(patch.object(module, "mul_shift_round", _recording(products)))
        s = initial_state(CAL)
        for x in trace:
            s, out = step(s, x, CAL)
            assert 0 <= out.clamp_force_req_raw <= CAL.clamp_max_raw
            assert 0 <= out.gain_raw <= 65534 and 0 <= out.clutch_torque_cmd_raw <= 65534
            assert -32767 <= out.accel_desired_raw <= 32767
            assert -32767 <= out.accel_measured_raw <= 32767
            assert -32767 <= out.slip_raw <= 32767
            assert out.mode in range(7)
            for name in ("integ", "tc_unm", "reengage_du", "clamp_raw", "steps"):
                assert INT32_MIN <= getattr(s, name) <= INT32_MAX
    assert len(products) > len(trace)  # the recorder saw the core's products
    assert max(products) < 2**62


def test_a_steady_car_never_gets_less_than_full_clamp():
    s = initial_state(CAL)
    x = EcuInputs(pedal_raw=31, engine_speed_raw=6000, engine_torque_raw=1100,
                  wheel_fl_raw=4841, wheel_fr_raw=4841, trans_speed_raw=6000, gear_raw=1)
    for _ in range(500):
        s, out = step(s, x, CAL)
        assert out.clamp_force_req_raw == CAL.clamp_max_raw
