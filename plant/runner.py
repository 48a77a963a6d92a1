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

from typing import Any

import numpy as np

from dbc.network import Network, load_network
from plant.compiled import advance_kernel, backend_name, sensors_kernel, use_compiled
from plant.engine import torque_from_pedal_nm
from plant.params import DrivelineParams, default_params
from plant.physics import PlantInputs, PlantModel, PlantState, step
from plant.quasi_static import RIGID_ACCEL, rigid_accel_m_s2
from plant.record import SERIES, step_row
from plant.scenario import Scenario
from plant.sensors import (
    frames_from_values,
    sensor_phys,
    sensor_table,
    sensor_values_raw,
)
from plant.trim import trimmed_state

__all__ = ["PREROLL_PERIODS", "SERIES", "PlantRunner"]

#: ECU periods on the trimmed state before a run, in every mode (the in-process loop and the
#: lock-step plant node both do them): 64 x 10 ms fill the ECU's 40 ms acceleration window,
#: its 20 ms pedal window and the E2E checkers' "valid after 2 good frames" many times over
PREROLL_PERIODS = 64


class PlantRunner:
    """The plant on a scenario, from its trimmed steady state."""

    def __init__(self, scenario: Scenario, params: DrivelineParams | None = None,
                 network: Network | None = None, *, compiled: bool | None = None,
                 **model_options: Any) -> None:
        self.scenario = scenario
        self.model = PlantModel(params or default_params(), scenario.gear,
                                backlash=scenario.backlash, **model_options)
        self.params = self.model.params
        self.net = network or load_network()
        self.k = 0  # plant steps done
        self.total_steps = int(round(scenario.duration_s / self.model.step_s))
        #: the plant is the compiled one (default: :func:`plant.compiled.use_compiled`'s choice)
        self.compiled = use_compiled(self.total_steps) if compiled is None else compiled
        self._pedal = scenario.pedal_trace_pct(self.model.step_s, self.total_steps + 1,
                                               self.params)
        state = trimmed_state(self.model, scenario.engine_speed_rpm,
                              scenario.engine_torque_nm(0.0), scenario.grade_rad)
        if self.compiled:
            self._kernel = advance_kernel()
            self._sensors = sensors_kernel()
            self._sensor_table = sensor_table(self.net)
            self._raw = np.zeros(len(self._sensor_table), dtype=np.int64)
            self._sensed_k = -1  # the step count _raw holds the sensors of (status 0)
            self._constants = np.array(self.model.constants, dtype=float)
            self._x = np.array(state, dtype=float)
            self._table = np.empty((self.total_steps, len(SERIES)))
        self._state = state
        self._rows: list[tuple[float, ...]] = []

    @property
    def state(self) -> PlantState:
        """The plant's state now."""
        if self.compiled:
            x = self._x
            return PlantState(float(x[0]), float(x[1]), float(x[2]), float(x[3]), float(x[4]),
                              float(x[5]), float(x[6]), bool(x[7]), int(x[8]), float(x[9]))
        return self._state

    @property
    def engine_torque_nm(self) -> float:
        """The engine torque demanded over the last step (before the first: at the start)."""
        return torque_from_pedal_nm(float(self._pedal[max(self.k - 1, 0)]), self.params)

    @property
    def backend(self) -> str:
        """Which plant runs: what a run records."""
        return backend_name(self.compiled)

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
        return float(self._pedal[self.k])

    def sensor_raw(self, clamp_actual_status: int = 0) -> dict[str, dict[str, int]]:
        """Every sensor signal now, as raw DBC values per message (E2E fields excluded)."""
        return frames_from_values(self.sensor_values(clamp_actual_status))

    def sensor_values(self, clamp_actual_status: int = 0) -> list[int]:
        """Every sensor signal now, as raw DBC values in
        :data:`plant.sensors.SENSOR_SIGNALS` order."""
        if self.compiled:
            if clamp_actual_status or self._sensed_k != self.k:
                self._sensors(self._x, self._constants, self._pedal, self.k, self.model.gear,
                              self.scenario.grade_rad, clamp_actual_status, self._sensor_table,
                              self._raw)
                self._sensed_k = -1 if clamp_actual_status else self.k
            return self._raw.tolist()
        st = self._state
        return sensor_values_raw(self.net, sensor_phys(
            st.omega_e_rad_s, st.omega_t_rad_s, st.omega_w_rad_s, self.engine_torque_nm,
            self.pedal_pct(), st.clamp_force_n, st.v_m_s, self.model.gear, self.model.ratio,
            self.scenario.grade_rad, clamp_actual_status))

    def advance(self, clamp_cmd_n: float, steps: int) -> None:
        """Integrate up to ``steps`` plant steps under ``clamp_cmd_n`` (stops at the end)."""
        lock_force_n = 0.99 * self.params.clamp_force_max_n
        grade = self.scenario.grade_rad
        if self.compiled:
            self.k += self._kernel(self._x, self._constants, float(clamp_cmd_n), grade,
                                   self._pedal, self.k, steps, lock_force_n, self._table,
                                   self.model.gear, self._sensor_table, self._raw)
            self._sensed_k = self.k
            return
        p, rows = self.params, self._rows
        for _ in range(min(steps, self.total_steps - self.k)):
            pedal = float(self._pedal[self.k])
            self._state, tr = step(self._state, PlantInputs(torque_from_pedal_nm(pedal, p),
                                                            clamp_cmd_n, grade), self.model)
            self.k += 1
            rows.append(step_row(self._state, tr, pedal, clamp_cmd_n, lock_force_n))

    def arrays(self) -> dict[str, np.ndarray]:
        """Every step so far, one array per :data:`SERIES` name, and the rigid car's
        acceleration at each (:data:`plant.quasi_static.RIGID_ACCEL`)."""
        if self.compiled:
            table = self._table[:self.k]
        else:
            table = np.asarray(self._rows, dtype=float).reshape(-1, len(SERIES))
        out = {key: table[:, i].copy() for i, key in enumerate(SERIES)}
        out[RIGID_ACCEL] = rigid_accel_m_s2(out, self.model, self.scenario.grade_rad)
        return out
