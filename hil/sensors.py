"""What the plant's sensors put on the bus, as raw DBC values: the one place where physical
plant quantities become the integers the ECU reads (MIL and the CAN nodes share it, so both
paths quantise identically, round half up as the codec does).

A sensor saturates at its signal's DBC range (it never sends an out-of-range value by itself).
"""

from __future__ import annotations

import math

from dbc.codec import phys_to_raw
from dbc.network import Network, SignalSpec
from ecu.calibration import VehicleData
from ecu.core import EcuInputs
from plant.params import DrivelineParams
from plant.physics import PlantModel, PlantState

__all__ = ["ecu_inputs_from_plant", "saturated_raw", "sensor_values", "vehicle_data"]

_RPM_PER_RAD_S = 30.0 / math.pi


def vehicle_data(p: DrivelineParams) -> VehicleData:
    """The ECU's calibration data, from the plant's parameters (the harness composes both)."""
    return VehicleData(
        flywheel_inertia_kg_m2=p.flywheel_inertia_kg_m2, wheel_inertia_kg_m2=p.wheel_inertia_kg_m2,
        mass_kg=p.mass_kg, wheel_radius_m=p.wheel_radius_m,
        rolling_coefficient=p.rolling_coefficient, drag_coefficient=p.drag_coefficient,
        frontal_area_m2=p.frontal_area_m2, air_density_kg_m3=p.air_density_kg_m3,
        gravity_m_s2=p.gravity_m_s2, gear_ratios=dict(p.gear_ratios),
        clutch_radius_m=p.clutch_radius_m, clamp_force_max_n=p.clamp_force_max_n)


def saturated_raw(sig: SignalSpec, value: float) -> int:
    return phys_to_raw(sig, min(max(value, sig.minimum), sig.maximum))


def sensor_values(st: PlantState, model: PlantModel, engine_torque_nm: float, pedal_pct: float,
                  grade_rad: float) -> dict[str, dict[str, float]]:
    """Physical sensor readings per message (the plant node encodes exactly these)."""
    return {
        "EMS_1": {"EngineSpeed": st.omega_e_rad_s * _RPM_PER_RAD_S,
                  "EngineTorqueActual": engine_torque_nm, "AccelPedalPos": pedal_pct},
        "ESC_WHEEL": {"WheelSpeedFL": st.omega_w_rad_s, "WheelSpeedFR": st.omega_w_rad_s},
        "TCU_1": {"TransInputSpeed": model.ratio * st.omega_t_rad_s * _RPM_PER_RAD_S,
                  "GearEngaged": float(model.gear), "ClampForceActual": st.clamp_force_n,
                  "ActuatorStatus": 0.0},
        "ESC_2": {"RoadGradient": grade_rad, "VehicleSpeed": st.v_m_s, "LongAccel": 0.0},
    }


def ecu_inputs_from_plant(net: Network, values: dict[str, dict[str, float]]) -> EcuInputs:
    """Quantise the sensor readings through the DBC and hand them to the ECU core (MIL)."""
    def raw(msg: str, sig: str) -> int:
        return saturated_raw(net.spec(msg).signals[sig], values[msg][sig])

    return EcuInputs(
        pedal_raw=raw("EMS_1", "AccelPedalPos"), engine_speed_raw=raw("EMS_1", "EngineSpeed"),
        engine_torque_raw=raw("EMS_1", "EngineTorqueActual"),
        wheel_fl_raw=raw("ESC_WHEEL", "WheelSpeedFL"),
        wheel_fr_raw=raw("ESC_WHEEL", "WheelSpeedFR"),
        trans_speed_raw=raw("TCU_1", "TransInputSpeed"), gear_raw=raw("TCU_1", "GearEngaged"),
        grade_raw=raw("ESC_2", "RoadGradient"),
        clamp_actual_raw=raw("TCU_1", "ClampForceActual"),
        actuator_status_raw=raw("TCU_1", "ActuatorStatus"),
    )
