"""The ``--param NAME=VALUE`` names every command shares (``hil run``, ``hil sweep``), with
their types and which part of the rig each one changes."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ecu.calibration import Calibration, CalibrationError, calibrate
from hil.errors import UsageError
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import Scenario, ScenarioError, load_scenario

__all__ = ["ECU_PARAMS", "MODEL_PARAMS", "SCENARIO_PARAMS", "build_calibration", "parse_params",
           "parse_value", "scenario_with"]

#: --param names that change the scenario
SCENARIO_PARAMS: dict[str, type] = {
    "gear": int, "backlash": bool, "engine_speed_rpm": float, "torque_from_nm": float,
    "torque_to_nm": float, "ramp_s": float, "event_s": float, "duration_s": float,
    "grade_rad": float,
}
#: --param names that change the plant model
MODEL_PARAMS: dict[str, type] = {"actuator_tau_s": float, "mu_scale": float}
#: --param names that change the ECU calibration
ECU_PARAMS: dict[str, type] = {"gain": float, "schedule": str, "gain_form": str,
                               "task_period_ms": float}
KNOWN = {**SCENARIO_PARAMS, **MODEL_PARAMS, **ECU_PARAMS}

#: physical range of the model and ECU parameters, stated once (the scenario's fields have
#: theirs in ``plant.scenario.FIELD_RANGES``); why in the comment
RANGES: dict[str, tuple[float, float]] = {
    "actuator_tau_s": (0.0, 0.5),  # ideal to a slow hydraulic actuator (paper's lag: 0.1 s)
    "mu_scale": (0.5, 1.5),  # +-50 % friction: worn or glazed facings; beyond, another clutch
    # N m s/rad. Below ~19.5 the I-law cannot close a persistent slip and the ECU stays in
    # re-engagement with the clamp at 0 N; from 20 up re-engagement's escalation relocks S1
    # and S2 within 5.8 s (measured 5.71 s at 20; tested); 2000: 4x the gain cap of Eq. 35
    "gain": (20.0, 2000.0),
}
#: the choices of the text parameters, and task_period_ms's
CHOICES: dict[str, tuple[Any, ...]] = {"schedule": ("paper", "constant"),
                                       "gain_form": ("after", "inside"),
                                       "task_period_ms": (5.0, 10.0)}
UNITS = {"gear": "", "backlash": "bool", "gain": "N m s/rad", "task_period_ms": "ms",
         "mu_scale": "", "schedule": "", "gain_form": ""}


def describe_params() -> str:
    """Every --param name with its unit and range, for the help text."""
    from plant.scenario import FIELD_RANGES

    parts = []
    for name in KNOWN:
        if name in CHOICES:
            what = "|".join(f"{c:g}" if isinstance(c, float) else c for c in CHOICES[name])
        else:
            lo_hi = FIELD_RANGES.get(name) or RANGES.get(name)
            what = f"{lo_hi[0]:g}..{lo_hi[1]:g}" if lo_hi else "true|false"
        unit = UNITS.get(name, {"nm": "N m"}.get(name.rsplit("_", 1)[-1],
                                                   name.rsplit("_", 1)[-1]))
        parts.append(f"{name}={what}" + (f" {unit}" if unit and unit != "bool" else ""))
    return "; ".join(parts)


def parse_value(name: str, text: str) -> Any:
    typ = KNOWN[name]
    try:
        if typ is bool:
            low = text.strip().lower()
            if low in ("1", "true", "on", "yes"):
                return True
            if low in ("0", "false", "off", "no"):
                return False
            raise ValueError
        value = typ(text)
    except ValueError:
        raise UsageError(f"--param {name}={text!r}: expected a {typ.__name__}") from None
    if name in CHOICES and value not in CHOICES[name]:
        shown = (f"{c:g}" if isinstance(c, float) else c for c in CHOICES[name])
        raise UsageError(f"--param {name}={text}: expected one of {', '.join(shown)}")
    if name in RANGES and not RANGES[name][0] <= value <= RANGES[name][1]:
        lo, hi = RANGES[name]
        raise UsageError(f"--param {name}={text}: expected {lo:g} to {hi:g}")
    return value


def parse_params(items: Sequence[str]) -> tuple[dict[str, Any], dict[str, Any],
                                                dict[str, Any]]:
    """(scenario, model, ECU) overrides from NAME=VALUE items."""
    scen: dict[str, Any] = {}
    model: dict[str, Any] = {}
    ecu: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or name not in KNOWN:
            raise UsageError(f"--param {item!r}: expected NAME=VALUE with NAME one of "
                             f"{', '.join(sorted(KNOWN))}")
        value = parse_value(name, text)
        target = scen if name in SCENARIO_PARAMS else model if name in MODEL_PARAMS else ecu
        target[name] = value
    if "gain" in ecu and ecu.get("schedule", "paper") != "constant":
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
        return calibrate(vehicle_data(default_params()), period_ms / 1000.0,
                         schedule=ecu.get("schedule", "paper"),
                         gain_form=ecu.get("gain_form", "after"), gain=ecu.get("gain"))
    except CalibrationError as exc:
        raise UsageError(f"--param: {exc}") from None
