"""The ECU's boundary: raw DBC values per message in, core inputs out, and back. Every
signal lands in its own input, and an invalid signal invalidates exactly its own input."""

import pytest

from ecu.core import EcuOutputs
from ecu.io import ECU_RX, inputs_from_raw, outputs_to_raw

RAW = {
    "EMS_1": {"AccelPedalPos": 11, "EngineSpeed": 12, "EngineTorqueActual": 13},
    "ESC_WHEEL": {"WheelSpeedFL": 21, "WheelSpeedFR": 22},
    "TCU_1": {"TransInputSpeed": 31, "GearEngaged": 2, "ClampForceActual": 33,
              "ActuatorStatus": 1},
    "ESC_2": {"RoadGradient": -41},
}
FIELDS = {  # input field <- (message, signal)
    "pedal_raw": ("EMS_1", "AccelPedalPos"), "engine_speed_raw": ("EMS_1", "EngineSpeed"),
    "engine_torque_raw": ("EMS_1", "EngineTorqueActual"),
    "wheel_fl_raw": ("ESC_WHEEL", "WheelSpeedFL"), "wheel_fr_raw": ("ESC_WHEEL", "WheelSpeedFR"),
    "trans_speed_raw": ("TCU_1", "TransInputSpeed"), "gear_raw": ("TCU_1", "GearEngaged"),
    "clamp_actual_raw": ("TCU_1", "ClampForceActual"),
    "actuator_status_raw": ("TCU_1", "ActuatorStatus"), "grade_raw": ("ESC_2", "RoadGradient"),
}
#: validity flag <- the signals it needs
NEEDS = {"pedal_ok": ("EMS_1", ["AccelPedalPos"]),
         "engine_ok": ("EMS_1", ["EngineSpeed", "EngineTorqueActual"]),
         "wheels_ok": ("ESC_WHEEL", ["WheelSpeedFL", "WheelSpeedFR"]),
         "trans_ok": ("TCU_1", ["TransInputSpeed", "GearEngaged"]),
         "grade_ok": ("ESC_2", ["RoadGradient"]),
         "actuator_ok": ("TCU_1", ["ClampForceActual", "ActuatorStatus"])}


def all_valid():
    return {m: dict.fromkeys(sigs, True) for m, sigs in RAW.items()}


def test_every_signal_lands_in_its_own_input():
    x = inputs_from_raw(RAW, all_valid())
    for field, (msg, sig) in FIELDS.items():
        assert getattr(x, field) == RAW[msg][sig], field
    assert all(getattr(x, flag) for flag in NEEDS)


def test_no_validity_given_means_valid_and_missing_messages_read_zero():
    x = inputs_from_raw({})
    assert all(getattr(x, f) == 0 for f in FIELDS) and all(getattr(x, f) for f in NEEDS)


@pytest.mark.parametrize("flag", sorted(NEEDS))
def test_an_invalid_signal_invalidates_exactly_its_own_input(flag):
    msg, sigs = NEEDS[flag]
    for sig in sigs:
        valid = all_valid()
        valid[msg][sig] = False
        x = inputs_from_raw(RAW, valid)
        broken = {f for f, (m, ss) in NEEDS.items() if m == msg and sig in ss}
        assert {f for f in NEEDS if not getattr(x, f)} == broken, (flag, sig)
    assert not getattr(inputs_from_raw(RAW, {}), flag)  # a message never heard: invalid


def test_the_ecu_reads_the_four_sensor_messages():
    assert tuple(ECU_RX) == ("EMS_1", "ESC_WHEEL", "TCU_1", "ESC_2")


SENT = {  # (frame, signal) <- output field
    ("CLUTCH_REQ", "ClampForceReq"): "clamp_force_req_raw",
    ("CLUTCH_REQ", "InterventionActive"): "intervention",
    ("CLUTCH_STATUS", "EcuMode"): "mode", ("CLUTCH_STATUS", "FaultPedal"): "fault_pedal",
    ("CLUTCH_STATUS", "FaultEngine"): "fault_engine",
    ("CLUTCH_STATUS", "FaultWheelSpeed"): "fault_wheel_speed",
    ("CLUTCH_STATUS", "FaultTransmission"): "fault_transmission",
    ("CLUTCH_STATUS", "FaultGradient"): "fault_gradient",
    ("CLUTCH_STATUS", "FaultActuator"): "fault_actuator",
    ("CLUTCH_STATUS", "ControllerGain"): "gain_raw",
    ("CLUTCH_STATUS", "ClutchTorqueCmd"): "clutch_torque_cmd_raw",
    ("CLUTCH_DIAG", "AccelDesired"): "accel_desired_raw",
    ("CLUTCH_DIAG", "AccelMeasured"): "accel_measured_raw",
    ("CLUTCH_DIAG", "SlipSpeed"): "slip_raw",
}


def test_outputs_go_to_their_frames_and_signals():
    out = EcuOutputs(*range(1, 15), implausible_events=9)
    frames = outputs_to_raw(out)
    assert {(m, s) for m, sigs in frames.items() for s in sigs} == set(SENT)
    for (msg, sig), field in SENT.items():
        assert frames[msg][sig] == getattr(out, field), (msg, sig)


def test_inputs_from_values_in_signal_order_equal_inputs_from_the_frames():
    import dataclasses

    from ecu.core import EcuInputs
    from ecu.io import INPUT_SIGNALS, inputs_from_values

    assert INPUT_SIGNALS == FIELDS
    assert list(INPUT_SIGNALS) == [f.name for f in dataclasses.fields(EcuInputs)][:10]
    values = [11 * (i + 1) for i in range(len(INPUT_SIGNALS))]
    frames: dict[str, dict[str, int]] = {}
    for (msg, sig), v in zip(INPUT_SIGNALS.values(), values, strict=True):
        frames.setdefault(msg, {})[sig] = v
    assert inputs_from_values(values) == inputs_from_raw(frames)
