"""What perfect sensors read: each value on its DBC signal, rounded half up, and a reading
beyond a signal's range is the range's end (a sensor at full scale), in both plants."""

from __future__ import annotations

import math

import numpy as np

from dbc.codec import phys_to_raw
from dbc.network import load_network
from plant import compiled
from plant.engine import torque_from_pedal_nm
from plant.params import default_params
from plant.physics import PlantModel
from plant.sensors import SENSOR_SIGNALS, sensor_frames_raw, sensor_table


def _raw(omega_e_rad_s: float) -> dict[str, dict[str, int]]:
    return sensor_frames_raw(load_network(), omega_e_rad_s, 20.0, 19.9, 55.0, 40.0, 3999.0,
                             6.4, 1, 12.98, -0.01)


def test_each_value_lands_on_its_signal_rounded_half_up() -> None:
    net = load_network()
    raw = _raw(300.0)
    sig = net.spec("EMS_1").signals["EngineSpeed"]
    assert raw["EMS_1"]["EngineSpeed"] == phys_to_raw(sig, 300.0 * 30.0 / math.pi)
    assert raw["ESC_2"]["RoadGradient"] == -100  # 1e-4 rad per bit
    assert raw["ESC_WHEEL"]["WheelSpeedFL"] == raw["ESC_WHEEL"]["WheelSpeedFR"] == 7960


def test_a_reading_beyond_the_signal_range_is_its_full_scale() -> None:
    sig = load_network().spec("EMS_1").signals["EngineSpeed"]
    assert _raw(1e6)["EMS_1"]["EngineSpeed"] == phys_to_raw(sig, sig.maximum)
    assert _raw(-50.0)["EMS_1"]["EngineSpeed"] == phys_to_raw(sig, sig.minimum)


def test_the_compiled_sensors_read_the_same_raw_values() -> None:
    net = load_network()
    model = PlantModel(default_params(), 1)
    kernel = compiled.sensors_kernel()
    for omega_e in (1e6, 300.0, -50.0, 157.07963267948966):
        x = np.array([0.0, omega_e, 20.0, 0.07, 19.9, 6.4, 3999.0, 1.0, 1.0, 0.0])
        pedal = np.array([40.0, 40.0])
        out = np.zeros(len(SENSOR_SIGNALS), dtype=np.int64)
        kernel(x, np.array(model.constants), pedal, 1, 1, -0.01, 0, sensor_table(net), out)
        torque = torque_from_pedal_nm(40.0, default_params())  # over the last step
        expected = sensor_frames_raw(net, omega_e, 20.0, 19.9, torque, 40.0, 3999.0, 6.4, 1,
                                     model.ratio, -0.01)
        assert out.tolist() == [expected[msg][name] for msg, name in SENSOR_SIGNALS]
