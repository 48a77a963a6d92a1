"""Helpers of the C core's tests: the logged inputs of whole events, the Python core's run of
them, and a replay executable of the C core built with chosen flags (sanitizers, mutants)."""

from __future__ import annotations

import os
import shutil
import subprocess
from functools import cache
from pathlib import Path

import pytest

from ecu import ccore
from ecu.calibration import Calibration, calibrate
from ecu.core import EcuInputs, EcuOutputs, EcuState, initial_state, step
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[3]
C_DIR = ROOT / "ecu" / "c"
REPLAY_C = Path(__file__).with_name("replay.c")
VEHICLE = vehicle_data(default_params())
SCENARIOS = ("tip-in", "tip-in-backlash", "tip-out")

needs_c = pytest.mark.skipif(not ccore.available(), reason=ccore.unavailable_reason())


def tool(name: str) -> str | None:
    """The system tool's path; under CI a missing tool fails instead of skipping."""
    path = shutil.which(name)
    if path is None and os.environ.get("CI") == "true":
        pytest.fail(f"{name} is required under CI=true (.ci/run installs it)")
    return path


def calibrations() -> dict[str, Calibration]:
    """Every law, schedule and gain form the calibration module makes, and the servo, at
    10 and 5 ms."""
    out = {}
    for period in (0.010, 0.005):
        ms = int(period * 1000)
        out[f"paper-{ms}ms"] = calibrate(VEHICLE, period)
        out[f"paper-constant-{ms}ms"] = calibrate(VEHICLE, period, schedule="constant")
        out[f"paper-inside-{ms}ms"] = calibrate(VEHICLE, period, gain_form="inside")
        out[f"feedforward-{ms}ms"] = calibrate(VEHICLE, period, law="feedforward")
        out[f"feedforward-servo-{ms}ms"] = out[f"feedforward-{ms}ms"].with_changes(
            servo_gate_q8=256, servo_evidence_raw=0)  # the servo ungated: on any actuator
    return out


@cache
def event_inputs(cal_name: str, scenario: str, gear: int) -> tuple[EcuInputs, ...]:
    """The raw inputs the ECU saw through a whole event on the in-process loop."""
    log: list[tuple[EcuInputs, EcuOutputs]] = []
    run(load_scenario(scenario).with_overrides(gear=gear), calibrations()[cal_name],
        ecu_log=log)
    return tuple(x for x, _ in log)


def python_run(cal: Calibration, inputs) -> list[tuple[EcuState, EcuOutputs]]:
    """The Python core's state and outputs after every step, from power-up."""
    st, rows = initial_state(cal), []
    for x in inputs:
        st, out = step(st, x, cal)
        rows.append((st, out))
    return rows


def build_replay(out_dir: Path, flags: list[str], source: Path | None = None) -> Path:
    """The replay executable of ``source`` (the core by default) built with ``flags``."""
    gcc = tool("gcc")
    if gcc is None:
        pytest.skip("gcc not found: the C core's builds are skipped")
    exe = out_dir / "replay"
    subprocess.run([gcc, "-std=c99", *flags, "-I", str(C_DIR), str(source or C_DIR / "ecu_core.c"),
                    str(REPLAY_C), "-o", str(exe)], check=True, capture_output=True, text=True)
    return exe


def replay(exe: Path, cal: Calibration, inputs, timeout_s: float = 120.0,
           env: dict[str, str] | None = None) -> list[tuple[EcuState, EcuOutputs]]:
    """Run the replay executable on ``inputs``: the state and outputs after every step."""
    m = ccore.load()
    ffi = m.ffi
    data = bytearray(ffi.buffer(ccore.c_calibration(cal, m)))
    for x in inputs:
        data += ffi.buffer(ccore._c_inputs(x, m))
    done = subprocess.run([str(exe)], input=bytes(data), capture_output=True, timeout=timeout_s,
                          env=env)
    if done.returncode != 0:
        raise AssertionError(f"replay exited {done.returncode}: {done.stderr.decode()[-2000:]}")
    n_st, n_out = ffi.sizeof("ecu_state_t"), ffi.sizeof("ecu_outputs_t")
    raw = done.stdout
    rows, at = [], n_st
    while at < len(raw):
        st = ffi.from_buffer("ecu_state_t *", raw[at:at + n_st])
        out = ffi.from_buffer("ecu_outputs_t *", raw[at + n_st:at + n_st + n_out])
        rows.append((ccore._py_state(st), ccore._py_outputs(out)))
        at += n_st + n_out
    return rows


def first_difference(a, b) -> str:
    """'' if the two runs are equal, else the first step and field that differ."""
    if len(a) != len(b):
        return f"{len(a)} steps against {len(b)}"
    for i, ((sa, oa), (sb, ob)) in enumerate(zip(a, b, strict=True)):
        for kind, x, y in (("state", sa, sb), ("outputs", oa, ob)):
            if x != y:
                diff = [f"{n} {getattr(x, n)} != {getattr(y, n)}" for n in x._fields
                        if getattr(x, n) != getattr(y, n)]
                return f"step {i}: {kind} {', '.join(diff)}"
    return ""
