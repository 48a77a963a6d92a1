"""Raw DBC signal values in, :class:`~ecu.core.EcuInputs` out; core outputs to raw frames.

Pure mapping, shared by the in-process loop and the ECU node, so both feed the core the same
integers. Signal and message names are the DBC's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from ecu.core import EcuInputs, EcuOutputs

__all__ = ["ECU_RX", "ECU_TX", "INPUT_SIGNALS", "inputs_from_raw", "inputs_from_values",
           "outputs_to_raw"]

#: messages the ECU acts on, and what it sends (names from the DBC)
ECU_RX = ("EMS_1", "ESC_WHEEL", "TCU_1", "ESC_2")
ECU_TX = ("CLUTCH_REQ", "CLUTCH_STATUS", "CLUTCH_DIAG")

Raw = Mapping[str, Mapping[str, int]]
Valid = Mapping[str, Mapping[str, bool]]


def _ok(valid: Valid | None, msg: str, *signals: str) -> bool:
    if valid is None:
        return True
    v = valid.get(msg, {})
    for s in signals:
        if not v.get(s, False):
            return False
    return True


#: the DBC signal of each raw field of :class:`~ecu.core.EcuInputs`, in field order
INPUT_SIGNALS = {
    "pedal_raw": ("EMS_1", "AccelPedalPos"), "engine_speed_raw": ("EMS_1", "EngineSpeed"),
    "engine_torque_raw": ("EMS_1", "EngineTorqueActual"),
    "wheel_fl_raw": ("ESC_WHEEL", "WheelSpeedFL"), "wheel_fr_raw": ("ESC_WHEEL", "WheelSpeedFR"),
    "trans_speed_raw": ("TCU_1", "TransInputSpeed"), "gear_raw": ("TCU_1", "GearEngaged"),
    "grade_raw": ("ESC_2", "RoadGradient"), "clamp_actual_raw": ("TCU_1", "ClampForceActual"),
    "actuator_status_raw": ("TCU_1", "ActuatorStatus"),
}


def inputs_from_raw(raw: Raw, valid: Valid | None = None) -> EcuInputs:
    """Core inputs from raw values per message; ``valid`` None means everything valid."""
    ems, esc, tcu, esc2 = (raw.get(m, {}) for m in ECU_RX)
    return EcuInputs(
        pedal_raw=ems.get("AccelPedalPos", 0), engine_speed_raw=ems.get("EngineSpeed", 0),
        engine_torque_raw=ems.get("EngineTorqueActual", 0),
        wheel_fl_raw=esc.get("WheelSpeedFL", 0), wheel_fr_raw=esc.get("WheelSpeedFR", 0),
        trans_speed_raw=tcu.get("TransInputSpeed", 0), gear_raw=tcu.get("GearEngaged", 0),
        grade_raw=esc2.get("RoadGradient", 0), clamp_actual_raw=tcu.get("ClampForceActual", 0),
        actuator_status_raw=tcu.get("ActuatorStatus", 0),
        pedal_ok=_ok(valid, "EMS_1", "AccelPedalPos"),
        engine_ok=_ok(valid, "EMS_1", "EngineSpeed", "EngineTorqueActual"),
        wheels_ok=_ok(valid, "ESC_WHEEL", "WheelSpeedFL", "WheelSpeedFR"),
        trans_ok=_ok(valid, "TCU_1", "TransInputSpeed", "GearEngaged"),
        grade_ok=_ok(valid, "ESC_2", "RoadGradient"),
        actuator_ok=_ok(valid, "TCU_1", "ClampForceActual", "ActuatorStatus"),
    )


def inputs_from_values(v: Sequence[int]) -> EcuInputs:
    """Core inputs from raw values in :data:`INPUT_SIGNALS` order, every signal valid: what
    :func:`inputs_from_raw` makes of the same values as frames, without building the frames
    (the in-process loop, once per period)."""
    return EcuInputs(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9])


def outputs_to_raw(out: EcuOutputs) -> dict[str, dict[str, int]]:
    """Raw signal values of the ECU's frames (E2E fields are the transmitter's)."""
    return {
        "CLUTCH_REQ": {"ClampForceReq": out.clamp_force_req_raw,
                       "InterventionActive": out.intervention},
        "CLUTCH_STATUS": {"EcuMode": out.mode, "FaultPedal": out.fault_pedal,
                          "FaultEngine": out.fault_engine,
                          "FaultWheelSpeed": out.fault_wheel_speed,
                          "FaultTransmission": out.fault_transmission,
                          "FaultGradient": out.fault_gradient,
                          "FaultActuator": out.fault_actuator, "ControllerGain": out.gain_raw,
                          "ClutchTorqueCmd": out.clutch_torque_cmd_raw},
        "CLUTCH_DIAG": {"AccelDesired": out.accel_desired_raw,
                        "AccelMeasured": out.accel_measured_raw, "SlipSpeed": out.slip_raw},
    }
