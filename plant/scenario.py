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
from dataclasses import asdict, dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from plant.engine import pedal_for_torque_pct

__all__ = ["Scenario", "ScenarioError", "load_scenario", "scenario_from_dict", "scenario_names"]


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
    source: str = ""  # the file it came from (empty for a shipped scenario): error messages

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

    def pedal_trace_pct(self, step_s: float, steps: int, params: Any) -> np.ndarray:
        """:meth:`pedal_pct` at ``k * step_s`` for ``k`` in ``range(steps)``, the same floats,
        each computed once: constant before the event and after the ramp, so only the ramp's
        steps call :meth:`pedal_pct` (a 60 s run has 60 000 steps and a 0.1 s ramp)."""
        t = np.arange(steps) * step_s  # k * step_s, as a Python int times a float
        before = t <= self.event_s
        after = ~before & ((self.ramp_s <= 0.0) | (t >= self.event_s + self.ramp_s))
        out = np.where(before, pedal_for_torque_pct(self.torque_from_nm, params),
                       pedal_for_torque_pct(self.torque_to_nm, params))
        for k in np.flatnonzero(~before & ~after):
            out[k] = self.pedal_pct(float(t[k]), params)
        return out

    def as_dict(self) -> dict[str, Any]:
        """Every field, JSON-ready: what :func:`scenario_from_dict` reads back (a run's
        description ships a scenario to another process this way)."""
        return asdict(self)

    def with_overrides(self, **changes: Any) -> Scenario:
        known = set(self.__dataclass_fields__) - {"name", "title", "control", "source"}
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
        source = str(path)
    else:
        res = resources.files("plant") / "scenarios" / f"{name_or_path}.toml"
        if not res.is_file():
            raise ScenarioError(f"scenario {name_or_path!r}: expected one of "
                                f"{', '.join(scenario_names())} or a path to a .toml file")
        text = res.read_text(encoding="utf-8")
        name = name_or_path
        source = ""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario {name_or_path!r}: not valid TOML ({exc})") from None
    return _from_dict(name, data, source)


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """The scenario :meth:`Scenario.as_dict` wrote, checked like a file's."""
    try:
        return _validated(Scenario(**data))
    except TypeError as exc:
        raise ScenarioError(f"scenario {data.get('name', '?')!r}: {exc}") from None


def _from_dict(name: str, data: dict[str, Any], source: str = "") -> Scenario:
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
            raise ScenarioError(f"scenario {name!r}{f' ({source})' if source else ''}: field "
                                f"{key!r} = {value!r}, expected {typ.__name__}")
        kwargs[key] = value
    extra = sorted(set(data) - set(_REQUIRED) - set(_OPTIONAL) - {"control", "name"})
    if extra:
        raise ScenarioError(f"scenario {name!r}: unknown field(s) {', '.join(extra)}")
    control = data.get("control", {})
    if not isinstance(control, dict):
        raise ScenarioError(f"scenario {name!r}: [control] must be a table")
    kwargs.setdefault("title", name)
    return _validated(Scenario(name=str(data.get("name", name)), control=control,
                               source=source, **kwargs))


#: the physical range of every numeric field, stated once (inclusive; why in the comment)
FIELD_RANGES: dict[str, tuple[float, float]] = {
    "gear": (1, 3),  # the paper's three ratios
    "engine_speed_rpm": (800.0, 6000.0),  # idle to the EA111's rev limit
    "torque_from_nm": (-10.0, 150.0),  # the engine map: closed-throttle drag to peak torque
    "torque_to_nm": (-10.0, 150.0),
    "ramp_s": (0.0, 10.0),  # a step to a slow roll-in; longer is no longer a tip-in
    "event_s": (0.0, 600.0),
    # a run's record is held in memory (16 floats a 1 ms step: 600 s is 77 MB) and 600 s
    # is 40x the longest manoeuvre here; longer runs are refused, not streamed
    "duration_s": (0.01, 600.0),
    "grade_rad": (-0.35, 0.35),  # +-35 % road grade, steeper than any public road
}


def _control_modes() -> tuple[str, ...]:
    """``[control] expected_mode`` values: the DBC's EcuMode names a scenario can call for,
    in snake case (TipInBacklash -> tip_in_backlash)."""
    from dbc.contract import MODE_NAMES

    names = list(MODE_NAMES.values())
    snake = ["".join("_" + c.lower() if c.isupper() else c for c in n).lstrip("_")
             for n in names]
    return tuple(n for n in snake if n.startswith("tip_"))


def _validated(s: Scenario) -> Scenario:
    where = f"scenario {s.name!r}" + (f" ({s.source})" if s.source else "")
    if s.gear not in (1, 2, 3):
        raise ScenarioError(f"{where}: field gear {s.gear}, expected 1, 2 or 3")
    for key, (lo, hi) in FIELD_RANGES.items():
        value = getattr(s, key)
        if not lo <= value <= hi:  # NaN fails too
            raise ScenarioError(f"{where}: field {key} = {value!r}, expected {lo:g} to {hi:g}")
    if s.event_s >= s.duration_s:
        raise ScenarioError(f"{where}: field event_s = {s.event_s!r}, expected less than "
                            f"duration_s ({s.duration_s:g})")
    mode = s.control.get("expected_mode")
    if mode is not None and mode not in _control_modes():
        raise ScenarioError(f"{where}: field control.expected_mode = {mode!r}, expected one "
                            f"of {', '.join(_control_modes())}")
    return s
