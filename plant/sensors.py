"""What perfect sensors read from the driveline: raw DBC values, saturated at each signal's range.

The plant's frames (:mod:`plant.runner`, both plants: :func:`sensor_phys` is compiled too) and
the verdict's shadow ECU read the same values through these functions. Quantised with the
codec's round-half-up rule (:func:`dbc.codec.rounded_raw`).
"""

from __future__ import annotations

import math

import numpy as np

from dbc.codec import rounded_raw
from dbc.network import Network

__all__ = ["SENSOR_LAYOUT", "SENSOR_SIGNALS", "frames_from_values", "sensor_frames_raw",
           "sensor_phys", "sensor_table", "sensor_values_raw"]

_RPM_PER_RAD_S = 30.0 / math.pi


#: the sensor signals, per message, in the order of :func:`sensor_phys`
SENSOR_LAYOUT = (("EMS_1", ("EngineSpeed", "EngineTorqueActual", "AccelPedalPos")),
                 ("ESC_WHEEL", ("WheelSpeedFL", "WheelSpeedFR")),
                 ("TCU_1", ("TransInputSpeed", "GearEngaged", "ClampForceActual",
                            "ActuatorStatus")),
                 ("ESC_2", ("RoadGradient", "VehicleSpeed", "LongAccel")))
#: (message, signal) of each value :func:`sensor_phys` returns
SENSOR_SIGNALS = tuple((msg, name) for msg, names in SENSOR_LAYOUT for name in names)

_tables: dict[int, tuple[Network, np.ndarray, list[list[float]]]] = {}


def _entry(net: Network) -> tuple[Network, np.ndarray, list[list[float]]]:
    """The network's sensor table, as an array and as lists, looked up once per network."""
    hit = _tables.get(id(net))
    if hit is None or hit[0] is not net:
        sigs = [net.spec(msg).signals[name] for msg, name in SENSOR_SIGNALS]
        table = np.array([(s.minimum, s.maximum, s.offset, s.scale) for s in sigs])
        hit = _tables[id(net)] = (net, table, table.tolist())
    return hit


def sensor_table(net: Network) -> np.ndarray:
    """Each sensor signal's (minimum, maximum, offset, scale), one row per
    :data:`SENSOR_SIGNALS` entry."""
    return _entry(net)[1]


def sensor_phys(omega_e_rad_s: float, omega_t_rad_s: float, omega_w_rad_s: float,
                engine_torque_nm: float, pedal_pct: float, clamp_force_n: float, v_m_s: float,
                gear: int, ratio: float, grade_rad: float,
                actuator_status: int) -> tuple[float, ...]:
    """What perfect sensors read from a driveline state, in :data:`SENSOR_SIGNALS` order
    (physical units of each signal; both plants call this)."""
    return (omega_e_rad_s * _RPM_PER_RAD_S, engine_torque_nm, pedal_pct,
            omega_w_rad_s, omega_w_rad_s,
            ratio * omega_t_rad_s * _RPM_PER_RAD_S, float(gear), clamp_force_n,
            float(actuator_status),
            grade_rad, v_m_s, 0.0)


def frames_from_values(raw: list[int]) -> dict[str, dict[str, int]]:
    """Raw sensor values in :data:`SENSOR_SIGNALS` order, grouped per message."""
    values = iter(raw)
    return {msg: {name: next(values) for name in names} for msg, names in SENSOR_LAYOUT}


def sensor_values_raw(net: Network, phys: tuple[float, ...]) -> list[int]:
    """:func:`sensor_phys`'s values as raw DBC values, each saturated at its signal's DBC
    range (a sensor reads its full scale beyond it), then rounded half up."""
    return [rounded_raw(min(max(v, lo), hi), offset, scale)
            for v, (lo, hi, offset, scale) in zip(phys, _entry(net)[2], strict=True)]


def sensor_frames_raw(net: Network, omega_e_rad_s: float, omega_t_rad_s: float,
                      omega_w_rad_s: float, engine_torque_nm: float, pedal_pct: float,
                      clamp_force_n: float, v_m_s: float, gear: int, ratio: float,
                      grade_rad: float, actuator_status: int = 0) -> dict[str, dict[str, int]]:
    """What perfect sensors read from a driveline state, as raw DBC values per message (E2E
    fields excluded): the plant's frames, and the verdict's shadow ECU's inputs."""
    return frames_from_values(sensor_values_raw(net, sensor_phys(
        omega_e_rad_s, omega_t_rad_s, omega_w_rad_s, engine_torque_nm, pedal_pct,
        clamp_force_n, v_m_s, gear, ratio, grade_rad, actuator_status)))
