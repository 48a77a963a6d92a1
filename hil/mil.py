"""Model-in-the-loop: the plant (and, once it exists, the ECU) in one process, no bus.

:func:`run_open_loop` runs a scenario with the clutch held at full clamp (``--no-control``) and
records every plant step into a :class:`Trace`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from plant.engine import torque_from_pedal_nm
from plant.params import DrivelineParams, default_params
from plant.physics import PlantInputs, PlantModel, step
from plant.scenario import Scenario
from plant.trim import trimmed_state

__all__ = ["Trace", "build_model", "run_open_loop"]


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
           "backlash_contact")


def build_model(scenario: Scenario, params: DrivelineParams | None = None,
                **model_options: Any) -> PlantModel:
    """The plant model for a scenario (its gear and backlash), with optional model options
    (``mu_scale``, ``actuator_tau_s``)."""
    return PlantModel(params or default_params(), scenario.gear, backlash=scenario.backlash,
                      **model_options)


def run_open_loop(scenario: Scenario, params: DrivelineParams | None = None,
                  **model_options: Any) -> Trace:
    """Run ``scenario`` with the clutch fully clamped throughout."""
    model = build_model(scenario, params, **model_options)
    p = model.params
    st = trimmed_state(model, scenario.engine_speed_rpm, scenario.engine_torque_nm(0.0),
                       scenario.grade_rad)
    steps = int(round(scenario.duration_s / model.step_s))
    rec: dict[str, list[float]] = {k: [] for k in _SERIES}
    full = p.clamp_force_max_n
    for k in range(steps):
        t = k * model.step_s
        pedal = scenario.pedal_pct(t, p)
        u = PlantInputs(torque_from_pedal_nm(pedal, p), full, scenario.grade_rad)
        st, tr = step(st, u, model)
        for key, val in (("t_s", st.t_s), ("accel_m_s2", tr.accel_m_s2), ("v_m_s", st.v_m_s),
                         ("omega_e_rad_s", st.omega_e_rad_s),
                         ("omega_t_rad_s", st.omega_t_rad_s),
                         ("omega_w_rad_s", st.omega_w_rad_s),
                         ("engine_torque_nm", tr.engine_torque_nm), ("pedal_pct", pedal),
                         ("clutch_torque_nm", tr.clutch_torque_nm),
                         ("shaft_torque_nm", tr.shaft_torque_nm),
                         ("clamp_force_n", st.clamp_force_n), ("clamp_cmd_n", full),
                         ("slip_rad_s", tr.slip_rad_s), ("clutch_loss_w", tr.clutch_loss_w),
                         ("locked", float(st.locked and st.clamp_force_n >= 0.99 * full)),
                         ("backlash_contact", float(tr.backlash_contact))):
            rec[key].append(val)
    return Trace(scenario=scenario, gear=scenario.gear,
                 series={k: np.asarray(v) for k, v in rec.items()})
