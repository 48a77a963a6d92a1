"""Model-in-the-loop: the plant and the ECU core in one process, no bus.

:func:`run` steps the plant at its 1 ms step and, every ECU task period, quantises the sensors
through the DBC (``hil.sensors``), steps the integer ECU core and applies its raw clamp-force
request (converted through the DBC) from that instant on: the same timing the lock-step rig
uses, so the CAN path can reproduce it bit for bit. Without an ECU (``--no-control``) the clutch
is held at full clamp. Every plant step is recorded into a :class:`Trace`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dbc.network import load_network
from ecu.calibration import Calibration
from ecu.core import EcuInputs, EcuOutputs, initial_state
from ecu.core import step as ecu_step
from hil.sensors import ecu_inputs_from_plant, sensor_values
from plant.engine import torque_from_pedal_nm
from plant.params import DrivelineParams, default_params
from plant.physics import PlantInputs, PlantModel, step
from plant.scenario import Scenario
from plant.trim import trimmed_state

__all__ = ["Trace", "build_model", "run", "run_open_loop"]


@dataclass
class Trace:
    """Per-plant-step record of one run (arrays of equal length)."""

    scenario: Scenario
    gear: int
    series: dict[str, np.ndarray] = field(default_factory=dict)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.series[key]


_SERIES = ("t_s", "accel_m_s2", "v_m_s", "omega_e_rad_s", "omega_t_rad_s", "omega_w_rad_s",
           "engine_torque_nm", "pedal_pct", "clutch_torque_nm", "shaft_torque_nm",
           "clamp_force_n", "clamp_cmd_n", "slip_rad_s", "clutch_loss_w", "locked",
           "backlash_contact", "ecu_mode", "gain_raw", "accel_desired_raw",
           "accel_measured_raw")


def build_model(scenario: Scenario, params: DrivelineParams | None = None,
                **model_options: Any) -> PlantModel:
    """The plant model for a scenario (its gear and backlash), with optional model options
    (``mu_scale``, ``actuator_tau_s``)."""
    return PlantModel(params or default_params(), scenario.gear, backlash=scenario.backlash,
                      **model_options)


def run_open_loop(scenario: Scenario, params: DrivelineParams | None = None,
                  **model_options: Any) -> Trace:
    """Run ``scenario`` with the clutch fully clamped throughout."""
    return run(scenario, None, params, **model_options)


def run(scenario: Scenario, cal: Calibration | None, params: DrivelineParams | None = None,
        *, ecu_log: list[tuple[EcuInputs, EcuOutputs]] | None = None,
        **model_options: Any) -> Trace:
    """Run ``scenario`` with the ECU calibrated by ``cal`` (None: no control). ``ecu_log``,
    if given, receives every ECU step's raw inputs and outputs."""
    model = build_model(scenario, params, **model_options)
    p = model.params
    net = load_network()
    clamp_sig = net.spec("CLUTCH_REQ").signals["ClampForceReq"]
    st = trimmed_state(model, scenario.engine_speed_rpm, scenario.engine_torque_nm(0.0),
                       scenario.grade_rad)
    steps = int(round(scenario.duration_s / model.step_s))
    full = p.clamp_force_max_n
    cmd_n = full
    ecu_every = 0
    ecu_state = None
    out: EcuOutputs | None = None
    if cal is not None:
        ecu_every = int(round(cal.task_period_us * 1e-6 / model.step_s))
        if ecu_every < 1 or abs(ecu_every * model.step_s - cal.task_period_us * 1e-6) > 1e-9:
            raise ValueError(f"ECU task period {cal.task_period_us} us: expected a multiple "
                             f"of the plant step ({model.step_s * 1e6:g} us)")
        ecu_state = initial_state(cal)
        # power-up before the run: fill the ECU's histories on the trimmed steady state
        for _ in range(64):
            pedal = scenario.pedal_pct(0.0, p)
            vals = sensor_values(st, model, torque_from_pedal_nm(pedal, p), pedal,
                                 scenario.grade_rad)
            ecu_state, out = ecu_step(ecu_state, ecu_inputs_from_plant(net, vals), cal)
    rec: dict[str, list[float]] = {k: [] for k in _SERIES}
    tf = torque_from_pedal_nm(scenario.pedal_pct(0.0, p), p)
    for k in range(steps):
        t = k * model.step_s
        pedal = scenario.pedal_pct(t, p)
        if ecu_state is not None and cal is not None and k % ecu_every == 0:
            vals = sensor_values(st, model, tf, pedal, scenario.grade_rad)
            x = ecu_inputs_from_plant(net, vals)
            ecu_state, out = ecu_step(ecu_state, x, cal)
            if ecu_log is not None:
                ecu_log.append((x, out))
            cmd_n = out.clamp_force_req_raw * clamp_sig.scale + clamp_sig.offset
        tf = torque_from_pedal_nm(pedal, p)
        st, tr = step(st, PlantInputs(tf, cmd_n, scenario.grade_rad), model)
        for key, val in (("t_s", st.t_s), ("accel_m_s2", tr.accel_m_s2), ("v_m_s", st.v_m_s),
                         ("omega_e_rad_s", st.omega_e_rad_s),
                         ("omega_t_rad_s", st.omega_t_rad_s),
                         ("omega_w_rad_s", st.omega_w_rad_s),
                         ("engine_torque_nm", tr.engine_torque_nm), ("pedal_pct", pedal),
                         ("clutch_torque_nm", tr.clutch_torque_nm),
                         ("shaft_torque_nm", tr.shaft_torque_nm),
                         ("clamp_force_n", st.clamp_force_n), ("clamp_cmd_n", cmd_n),
                         ("slip_rad_s", tr.slip_rad_s), ("clutch_loss_w", tr.clutch_loss_w),
                         ("locked", float(st.locked and st.clamp_force_n >= 0.99 * full)),
                         ("backlash_contact", float(tr.backlash_contact)),
                         ("ecu_mode", float(out.mode) if out else 0.0),
                         ("gain_raw", float(out.gain_raw) if out else 0.0),
                         ("accel_desired_raw", float(out.accel_desired_raw) if out else 0.0),
                         ("accel_measured_raw", float(out.accel_measured_raw) if out else 0.0)):
            rec[key].append(val)
    return Trace(scenario=scenario, gear=scenario.gear,
                 series={k: np.asarray(v) for k, v in rec.items()})
