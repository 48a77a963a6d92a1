"""The core's ports: one period's inputs and outputs, in the DBC's raw units."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

__all__ = ["EcuInputs", "EcuOutputs"]


@dataclass(frozen=True, slots=True)
class EcuInputs:
    """Raw DBC values and their validity (from the receiver's checks)."""

    pedal_raw: int  # AccelPedalPos, 0.4 %
    engine_speed_raw: int  # EngineSpeed, 0.25 rpm
    engine_torque_raw: int  # EngineTorqueActual, 0.1 Nm offset -100 Nm
    wheel_fl_raw: int  # WheelSpeedFL, 0.0025 rad/s
    wheel_fr_raw: int  # WheelSpeedFR
    trans_speed_raw: int  # TransInputSpeed, 0.25 rpm
    gear_raw: int  # GearEngaged
    grade_raw: int = 0  # RoadGradient, 1e-4 rad
    clamp_actual_raw: int = 0  # ClampForceActual, 0.1 N
    actuator_status_raw: int = 0  # ActuatorStatus
    pedal_ok: bool = True
    engine_ok: bool = True
    wheels_ok: bool = True
    trans_ok: bool = True
    grade_ok: bool = True
    actuator_ok: bool = True


class EcuOutputs(NamedTuple):
    """Raw values for CLUTCH_REQ, CLUTCH_STATUS and CLUTCH_DIAG."""

    clamp_force_req_raw: int
    intervention: int
    mode: int
    fault_pedal: int
    fault_engine: int
    fault_wheel_speed: int
    fault_transmission: int
    fault_gradient: int
    fault_actuator: int
    gain_raw: int  # 0.1 N m s/rad
    clutch_torque_cmd_raw: int  # 0.01 N m
    accel_desired_raw: int  # 0.001 rad/s^2
    accel_measured_raw: int
    slip_raw: int  # 0.25 rpm
    implausible_events: int = 0  # pedal events the engine torque did not follow
