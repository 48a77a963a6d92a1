"""Scenarios as data: the paper's manoeuvres (SPEC §5) read from TOML files.

A scenario is an operating point (gear, engine speed, grade) and an engine-torque ramp
``torque_from_nm -> torque_to_nm`` over ``ramp_s`` starting at ``event_s``. The plant turns the
torque into an accelerator-pedal trace through the engine map, so the ECU sees the driver's
pedal, and the plant sees the engine torque the paper prescribes. The ``[control]`` table is
opaque to the plant: the harness hands it to the ECU.

Files live in ``plant/scenarios/NAME.toml``; a path to any other TOML file works too.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from plant.engine import pedal_for_torque_pct

__all__ = ["Scenario", "ScenarioError", "load_scenario", "scenario_names"]


class ScenarioError(ValueError):
    """A scenario name, file or field is not what is expected."""


@dataclass(frozen=True)
class Scenario:
    name: str
    title: str
    gear: int
    engine_speed_rpm: float  # at the start, trimmed steady state
    torque_from_nm: float
    torque_to_nm: float
    ramp_s: float
    event_s: float
    duration_s: float
    grade_rad: float = 0.0
    backlash: bool = True
    control: dict[str, Any] = field(default_factory=dict)

    def engine_torque_nm(self, t_s: float) -> float:
        """The prescribed engine torque at time ``t_s`` (linear ramp)."""
        if t_s <= self.event_s:
            return self.torque_from_nm
        if self.ramp_s <= 0.0 or t_s >= self.event_s + self.ramp_s:
            return self.torque_to_nm
        frac = (t_s - self.event_s) / self.ramp_s
        return self.torque_from_nm + frac * (self.torque_to_nm - self.torque_from_nm)

    def pedal_pct(self, t_s: float, params: Any) -> float:
        """Accelerator pedal (%) that makes :meth:`engine_torque_nm` through the engine map."""
        return pedal_for_torque_pct(self.engine_torque_nm(t_s), params)

    def with_overrides(self, **changes: Any) -> Scenario:
        known = set(self.__dataclass_fields__) - {"name", "title", "control"}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ScenarioError(f"unknown scenario field(s) {', '.join(unknown)}; "
                                f"expected some of {', '.join(sorted(known))}")
        return _validated(replace(self, **changes))


_REQUIRED = {"gear": int, "engine_speed_rpm": float, "torque_from_nm": float,
             "torque_to_nm": float, "ramp_s": float, "event_s": float, "duration_s": float}
_OPTIONAL = {"grade_rad": float, "backlash": bool, "title": str}


def scenario_names() -> list[str]:
    """Names of the scenarios shipped with the package."""
    folder = resources.files("plant") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str) -> Scenario:
    """A shipped scenario by name (``tip-in``) or a TOML file by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.exists():
        text = path.read_text(encoding="utf-8")
        name = path.stem
    else:
        res = resources.files("plant") / "scenarios" / f"{name_or_path}.toml"
        if not res.is_file():
            raise ScenarioError(f"scenario {name_or_path!r}: expected one of "
                                f"{', '.join(scenario_names())} or a path to a .toml file")
        text = res.read_text(encoding="utf-8")
        name = name_or_path
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario {name_or_path!r}: not valid TOML ({exc})") from None
    return _from_dict(name, data)


def _from_dict(name: str, data: dict[str, Any]) -> Scenario:
    kwargs: dict[str, Any] = {}
    for key, typ in {**_REQUIRED, **_OPTIONAL}.items():
        if key not in data:
            if key in _REQUIRED:
                raise ScenarioError(f"scenario {name!r}: missing field {key!r}")
            continue
        value = data[key]
        if typ is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, typ) or (typ is int and isinstance(value, bool)):
            raise ScenarioError(f"scenario {name!r}: field {key!r} = {value!r}, "
                                f"expected {typ.__name__}")
        kwargs[key] = value
    extra = sorted(set(data) - set(_REQUIRED) - set(_OPTIONAL) - {"control", "name"})
    if extra:
        raise ScenarioError(f"scenario {name!r}: unknown field(s) {', '.join(extra)}")
    control = data.get("control", {})
    if not isinstance(control, dict):
        raise ScenarioError(f"scenario {name!r}: [control] must be a table")
    kwargs.setdefault("title", name)
    return _validated(Scenario(name=str(data.get("name", name)), control=control, **kwargs))


def _validated(s: Scenario) -> Scenario:
    if s.gear not in (1, 2, 3):
        raise ScenarioError(f"scenario {s.name!r}: gear {s.gear}, expected 1, 2 or 3")
    if not 0.0 <= s.event_s < s.duration_s:
        raise ScenarioError(f"scenario {s.name!r}: event_s {s.event_s}, expected 0 <= event_s "
                            f"< duration_s ({s.duration_s})")
    if s.ramp_s < 0.0:
        raise ScenarioError(f"scenario {s.name!r}: ramp_s {s.ramp_s}, expected >= 0")
    if s.engine_speed_rpm <= 0.0:
        raise ScenarioError(f"scenario {s.name!r}: engine_speed_rpm {s.engine_speed_rpm}, "
                            f"expected > 0")
    return s
