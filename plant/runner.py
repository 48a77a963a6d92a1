"""A scenario run of the plant, one ECU period at a time: the piece the in-process loop and the
plant node share, so both feed the ECU the same raw values and apply its requests at the same
instants (lock-step over CAN reproduces MIL bit for bit because of this module).

Per period: :meth:`PlantRunner.sensor_raw` gives every sensor signal as its raw DBC value
(quantised with the codec's round-half-up rule, saturated at the signal's range), then
:meth:`PlantRunner.advance` integrates ``steps`` plant steps under a clamp-force command and
records every step (:meth:`PlantRunner.arrays` gives the run so far, one array per
:data:`SERIES` name).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dbc.codec import phys_to_raw
from dbc.network import Network, SignalSpec, load_network
from plant.engine import torque_from_pedal_nm
from plant.params import DrivelineParams, default_params
from plant.physics import PlantInputs, PlantModel, step
from plant.scenario import Scenario
from plant.trim import trimmed_state

__all__ = ["PREROLL_PERIODS", "SERIES", "PlantRunner", "saturated_raw"]

#: ECU periods on the trimmed state before a run, in every mode (the in-process loop and the
#: lock-step plant node both do them): 64 x 10 ms fill the ECU's 40 ms acceleration window,
#: its 20 ms pedal window and the E2E checkers' "valid after 2 good frames" many times over
PREROLL_PERIODS = 64

_RPM_PER_RAD_S = 30.0 / math.pi

#: the per-step record of a run
SERIES = ("t_s", "accel_m_s2", "v_m_s", "omega_e_rad_s", "omega_t_rad_s", "omega_w_rad_s",
          "engine_torque_nm", "pedal_pct", "clutch_torque_nm", "shaft_torque_nm",
          "clamp_force_n", "clamp_cmd_n", "slip_rad_s", "clutch_loss_w", "locked",
          "backlash_contact")


def saturated_raw(sig: SignalSpec, value: float) -> int:
    """Raw value of a sensor reading; a sensor saturates at its signal's DBC range."""
    return phys_to_raw(sig, min(max(value, sig.minimum), sig.maximum))


def sensor_frames_raw(net: Network, omega_e_rad_s: float, omega_t_rad_s: float,
                      omega_w_rad_s: float, engine_torque_nm: float, pedal_pct: float,
                      clamp_force_n: float, v_m_s: float, gear: int, ratio: float,
                      grade_rad: float, actuator_status: int = 0) -> dict[str, dict[str, int]]:
    """What perfect sensors read from a driveline state, as raw DBC values per message (E2E
    fields excluded): the plant's frames, and the verdict's shadow ECU's inputs."""
    phys = {
        "EMS_1": {"EngineSpeed": omega_e_rad_s * _RPM_PER_RAD_S,
                  "EngineTorqueActual": engine_torque_nm, "AccelPedalPos": pedal_pct},
        "ESC_WHEEL": {"WheelSpeedFL": omega_w_rad_s, "WheelSpeedFR": omega_w_rad_s},
        "TCU_1": {"TransInputSpeed": ratio * omega_t_rad_s * _RPM_PER_RAD_S,
                  "GearEngaged": float(gear), "ClampForceActual": clamp_force_n,
                  "ActuatorStatus": float(actuator_status)},
        "ESC_2": {"RoadGradient": grade_rad, "VehicleSpeed": v_m_s, "LongAccel": 0.0},
    }
    out: dict[str, dict[str, int]] = {}
    for msg, values in phys.items():
        sigs = net.spec(msg).signals
        out[msg] = {name: saturated_raw(sigs[name], v) for name, v in values.items()}
    return out


class PlantRunner:
    """The plant on a scenario, from its trimmed steady state."""

    def __init__(self, scenario: Scenario, params: DrivelineParams | None = None,
                 network: Network | None = None, **model_options: Any) -> None:
        self.scenario = scenario
        self.model = PlantModel(params or default_params(), scenario.gear,
                                backlash=scenario.backlash, **model_options)
        self.params = self.model.params
        self.net = network or load_network()
        self.state = trimmed_state(self.model, scenario.engine_speed_rpm,
                                   scenario.engine_torque_nm(0.0), scenario.grade_rad)
        self.k = 0  # plant steps done
        self.total_steps = int(round(scenario.duration_s / self.model.step_s))
        self.engine_torque_nm = torque_from_pedal_nm(scenario.pedal_pct(0.0, self.params),
                                                     self.params)
        self._rows: list[tuple[float, ...]] = []

    @property
    def t_s(self) -> float:
        return self.k * self.model.step_s

    def steps_per(self, period_s: float) -> int:
        """Plant steps in ``period_s`` (an ECU task period); it must be a whole number of
        plant steps: the ECU's request applies at a step boundary in every mode."""
        step_s = self.model.step_s
        n = int(round(period_s / step_s))
        if n < 1 or abs(n * step_s - period_s) > 1e-9:
            raise ValueError(f"ECU task period {period_s * 1e3:g} ms: expected a multiple of "
                             f"the plant step ({step_s * 1e3:g} ms)")
        return n

    @property
    def done(self) -> bool:
        return self.k >= self.total_steps

    def pedal_pct(self) -> float:
        return self.scenario.pedal_pct(self.t_s, self.params)

    def sensor_raw(self, clamp_actual_status: int = 0) -> dict[str, dict[str, int]]:
        """Every sensor signal now, as raw DBC values per message (E2E fields excluded)."""
        st = self.state
        return sensor_frames_raw(self.net, st.omega_e_rad_s, st.omega_t_rad_s, st.omega_w_rad_s,
                                 self.engine_torque_nm, self.pedal_pct(), st.clamp_force_n,
                                 st.v_m_s, self.model.gear, self.model.ratio,
                                 self.scenario.grade_rad, clamp_actual_status)

    def advance(self, clamp_cmd_n: float, steps: int) -> None:
        """Integrate up to ``steps`` plant steps under ``clamp_cmd_n`` (stops at the end)."""
        p, rows = self.params, self._rows
        lock_force_n = 0.99 * p.clamp_force_max_n
        grade = self.scenario.grade_rad
        for _ in range(steps):
            if self.done:
                return
            pedal = self.pedal_pct()
            tf = torque_from_pedal_nm(pedal, p)
            self.engine_torque_nm = tf
            st, tr = step(self.state, PlantInputs(tf, clamp_cmd_n, grade), self.model)
            self.state = st
            self.k += 1
            # one tuple per step, in SERIES order (16 list appends per step cost more than
            # the step's physics)
            rows.append((st.t_s, tr.accel_m_s2, st.v_m_s, st.omega_e_rad_s, st.omega_t_rad_s,
                         st.omega_w_rad_s, tr.engine_torque_nm, pedal, tr.clutch_torque_nm,
                         tr.shaft_torque_nm, st.clamp_force_n, clamp_cmd_n, tr.slip_rad_s,
                         tr.clutch_loss_w, float(st.locked and st.clamp_force_n >= lock_force_n),
                         float(tr.backlash_contact)))

    def arrays(self) -> dict[str, np.ndarray]:
        """Every step so far, one array per :data:`SERIES` name."""
        table = np.asarray(self._rows, dtype=float).reshape(-1, len(SERIES))
        return {key: table[:, i].copy() for i, key in enumerate(SERIES)}
