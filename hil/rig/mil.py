"""Model-in-the-loop: the plant and the ECU core in one process, no bus.

:func:`run` advances the plant (``plant.runner``) one ECU task period at a time: the sensors'
raw DBC values go through ``ecu.io`` into the integer core, and its raw clamp-force request,
converted through the DBC, applies from that instant on -- the same values and timing the
lock-step rig uses over CAN, so the two give identical numbers. Without an ECU
(``--no-control``) the clutch is held at full clamp.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from dbc.codec import raw_to_phys
from dbc.network import load_network
from ecu.calibration import Calibration
from ecu.core import EcuInputs, EcuOutputs
from ecu.cores import make_core
from ecu.io import INPUT_SIGNALS, inputs_from_values
from hil.rig.result import RigError, RunResult
from hil.spec import RunSpec
from hil.trace import Trace
from plant.params import DrivelineParams
from plant.runner import PREROLL_PERIODS, PlantRunner
from plant.scenario import Scenario
from plant.sensors import SENSOR_SIGNALS

__all__ = ["Trace", "run", "run_mil", "run_open_loop"]


def run_open_loop(scenario: Scenario, params: DrivelineParams | None = None,
                  **model_options: Any) -> Trace:
    """Run ``scenario`` with the clutch fully clamped throughout."""
    return run(scenario, None, params, **model_options)


def run(scenario: Scenario, cal: Calibration | None, params: DrivelineParams | None = None,
        *, ecu_log: list[tuple[EcuInputs, EcuOutputs]] | None = None,
        progress: Callable[[float, float], None] | None = None,
        compiled: bool | None = None, **model_options: Any) -> Trace:
    """Run ``scenario`` with the ECU calibrated by ``cal`` (None: no control). ``ecu_log``,
    if given, receives every ECU step's raw inputs and outputs (pre-roll excluded);
    ``progress(sim_s, duration_s)`` is called every simulated second; ``compiled``: the plant
    (``PlantRunner``'s default if None)."""
    net = load_network()
    delay_s = float(model_options.pop("input_delay_s", 0.0))
    runner = PlantRunner(scenario, params, net, compiled=compiled, **model_options)
    full = runner.params.clamp_force_max_n
    clamp_sig = net.spec("CLUTCH_REQ").signals["ClampForceReq"]
    outputs: list[EcuOutputs] = []  # the ECU's outputs of each period
    held: list[int] = []  # the plant steps each was held for
    if cal is None:
        while not runner.done:  # a second at a time, for the progress line
            runner.advance(full, int(round(1.0 / runner.model.step_s)))
            if progress is not None:
                progress(runner.t_s, scenario.duration_s)
        out = None
        every = runner.total_steps
    else:
        every = runner.steps_per(cal.task_period_us * 1e-6)
        delay = _InputDelay(runner, every, delay_s)
        core = make_core(cal)
        for _ in range(PREROLL_PERIODS):
            out = core.step(_inputs(runner.sensor_values()))
        while not runner.done:
            x = _inputs(delay.sensors())
            out = core.step(x)
            if ecu_log is not None:
                ecu_log.append((x, out))
            n0 = runner.k
            if progress is not None and n0 % 1000 == 0:
                progress(runner.t_s, scenario.duration_s)
            delay.advance(raw_to_phys(clamp_sig, out.clamp_force_req_raw))
            outputs.append(out)
            held.append(runner.k - n0)
    series = runner.arrays()
    n = len(series["t_s"])
    for key, field in _ECU_SERIES.items():
        series[key] = (np.repeat([getattr(o, field) for o in outputs], held) if outputs
                       else np.zeros(n))
    return Trace(scenario=scenario, gear=scenario.gear, series=series,
                 plant_backend=runner.backend, ecu_core="" if cal is None else core.name)


#: the ECU's outputs a trace records, held over the plant steps of their period
_ECU_SERIES = {"ecu_mode": "mode", "gain_raw": "gain_raw",
               "accel_desired_raw": "accel_desired_raw",
               "accel_measured_raw": "accel_measured_raw"}


#: where each raw field of EcuInputs is among the plant's sensor values
_INPUT_INDEX = tuple(SENSOR_SIGNALS.index(sig) for sig in INPUT_SIGNALS.values())


def _inputs(values: list[int]) -> EcuInputs:
    """The ECU's inputs from the plant's raw sensor values (every signal valid)."""
    return inputs_from_values([values[i] for i in _INPUT_INDEX])


class _InputDelay:
    """The ECU's inputs as the sensors read them ``delay_s`` ago (a whole number of plant
    steps): the plant is advanced in two parts around the step the next period's inputs are
    sampled at, so a delay costs no extra plant steps and no interpolation."""

    def __init__(self, runner: PlantRunner, every: int, delay_s: float) -> None:
        self.runner, self.every = runner, every
        self.delay = int(round(delay_s / runner.model.step_s))
        if delay_s < 0.0 or abs(self.delay * runner.model.step_s - delay_s) > 1e-9:
            raise ValueError(f"input_delay_s {delay_s:g}: expected a multiple of the plant "
                             f"step ({runner.model.step_s:g} s), >= 0")
        self.offset = (-self.delay) % every  # sampling step within each period
        self.samples: dict[int, list[int]] = {}
        self.first = runner.sensor_values()

    def sensors(self) -> list[int]:
        if self.delay == 0:
            return self.runner.sensor_values()
        k = self.runner.k - self.delay
        for old in [j for j in self.samples if j < k]:
            del self.samples[old]
        return self.samples.get(k, self.first)  # before the first sample: the trimmed start

    def advance(self, clamp_n: float) -> None:
        r = self.runner
        if self.offset:  # (0 without a delay or with a whole-period one)
            r.advance(clamp_n, self.offset)
        if self.delay:
            self.samples[r.k] = r.sensor_values()
        r.advance(clamp_n, self.every - self.offset)


def run_mil(spec: RunSpec, progress: Callable[[float, float], None] | None = None) -> RunResult:
    """The in-process runner: ``spec`` with no bus (its ``bus``, ``logs`` and ``faults`` must
    be empty)."""
    if spec.logs or spec.faults or spec.bus.interface or spec.bus.channel:
        raise RigError("--interface/--channel/--log/--fault: expected --lockstep or "
                       "--realtime (--mil has no bus)")
    t0 = time.monotonic()
    try:
        options: dict[str, Any] = dict(spec.model_options)
        trace = run(spec.scenario, spec.calibration, progress=progress, **options)
    except ValueError as exc:
        raise RigError(str(exc)) from None
    return RunResult(trace, "mil", "none", time.monotonic() - t0, {},
                     {"backend": trace.plant_backend},
                     {"core": trace.ecu_core} if trace.ecu_core else {})
