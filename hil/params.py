"""The ``--param NAME=VALUE`` names every command shares (``hil run``, ``hil sweep``), with
their types and which part of the rig each one changes."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ecu.calibration import GAIN_LSB, Calibration, CalibrationError, calibrate
from hil.errors import UsageError
from hil.vehicle import vehicle_data
from plant.options import (
    MODEL_PARAMS,
    PLANT_PARAMS,
    SCENARIO_PARAMS,
    Param,
    ParamError,
    parse_items,
)
from plant.params import default_params
from plant.scenario import Scenario, ScenarioError, load_scenario

__all__ = ["ECU_PARAMS", "KNOWN", "MODEL_PARAMS", "SCENARIO_PARAMS", "build_calibration",
           "describe_params", "parse_params", "scenario_with"]

#: the shipped control law: the feed-forward law wins the robustness benchmark (181 misses of
#: the targets over its 225 cases against the paper's law's 444; docs/robust); the paper's
#: law stays one --param away (law=paper) and is what `hil paper` reproduces
DEFAULT_LAW = "feedforward"

#: --param names that change the ECU calibration; why each range, in the comment
ECU_PARAMS: dict[str, Param] = {p.name: p for p in (
    # Below ~19.5 the I-law cannot close a persistent slip and the ECU stays in
    # re-engagement with the clamp at 0 N; from 20 up re-engagement's escalation relocks S1
    # and S2 within 5.8 s (measured 5.71 s at 20; tested); 2000: 4x the gain cap of Eq. 35
    Param("gain", float, "N m s/rad", 20.0, 2000.0,
          help="all three constant gains (with schedule=constant)"),
    Param("schedule", str, choices=("paper", "constant"), help="gain programme"),
    Param("law", str, choices=("paper", "feedforward"), help="control law"),
    # the paper's law's cap on a gain programme (500 shipped): 5000 is "uncapped" for S1-S3
    Param("gain_max", float, "N m s/rad", 50.0, 5000.0, help="the gain programmes' cap"),
    Param("gain_form", str, choices=("after", "inside"), help="where the gain sits"),
    Param("task_period_ms", float, "ms", choices=(5.0, 10.0), help="ECU task period"),
)}
#: every --param name, in the order the help lists them
KNOWN: dict[str, Param] = {**PLANT_PARAMS, **ECU_PARAMS}


def describe_params() -> str:
    """Every --param name with its unit and range, for the help text."""
    return "; ".join(p.describe() for p in KNOWN.values())


def parse_params(items: Sequence[str]) -> tuple[dict[str, Any], dict[str, Any],
                                                dict[str, Any]]:
    """(scenario, model, ECU) overrides from NAME=VALUE items."""
    try:
        values = parse_items(items, KNOWN)
    except ParamError as exc:
        raise UsageError(str(exc)) from None
    scen = {k: v for k, v in values.items() if k in SCENARIO_PARAMS}
    model = {k: v for k, v in values.items() if k in MODEL_PARAMS}
    ecu = {k: v for k, v in values.items() if k in ECU_PARAMS}
    if "schedule" in ecu:  # a gain programme is the paper's law's
        if ecu.setdefault("law", "paper") != "paper":
            raise UsageError(f"--param schedule={ecu['schedule']}: a choice of the paper's "
                             "law; expected law=paper with it")
    if "gain" in ecu and ecu.get("law", DEFAULT_LAW) == "paper" and \
            ecu.get("schedule", "paper") != "constant":
        raise UsageError(f"--param gain={ecu['gain']:g}: has no effect with the paper's gain "
                         "programmes; add --param schedule=constant")
    return scen, model, ecu


def scenario_with(ref: str, overrides: dict[str, Any]) -> Scenario:
    """A scenario by name or path, with --param overrides; one clear error otherwise."""
    try:
        scenario = load_scenario(ref)
        return scenario.with_overrides(**overrides) if overrides else scenario
    except ScenarioError as exc:
        raise UsageError(str(exc)) from None


def build_calibration(ecu: dict[str, Any], calibration_file: str | None = None) -> Calibration:
    """The ECU calibration for a run: a file, or computed from the plant's parameters with
    the --param overrides (``gain`` sets all three constant gains)."""
    if calibration_file:
        try:
            return Calibration.load(calibration_file)
        except OSError as exc:
            raise UsageError(f"--calibration {calibration_file}: {exc.strerror}") from None
        except CalibrationError as exc:
            raise UsageError(f"--calibration {calibration_file}: {exc}") from None
    period_ms = ecu.get("task_period_ms", 10.0)
    try:
        cal = calibrate(vehicle_data(default_params()), period_ms / 1000.0,
                        schedule=ecu.get("schedule", "paper"),
                        gain_form=ecu.get("gain_form", "after"), gain=ecu.get("gain"),
                        law=ecu.get("law", DEFAULT_LAW))
        if "gain_max" in ecu:
            cal = cal.with_changes(gain_max=int(round(ecu["gain_max"] / GAIN_LSB)))
        return cal
    except CalibrationError as exc:
        raise UsageError(f"--param: {exc}") from None
