"""The ``--param NAME=VALUE`` table of the plant: every scenario field and model option a run
may override, with its type, SI unit, physical range and help, stated once. ``hil`` adds the
ECU's knobs to the same kind of table (:mod:`hil.params`); ``python -m plant`` and ``hil run``
parse with it, so the two can never disagree."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from plant.scenario import FIELD_RANGES

__all__ = ["MODEL_PARAMS", "PLANT_PARAMS", "SCENARIO_PARAMS", "Param", "ParamError",
           "parse_items"]

_TRUE, _FALSE = ("1", "true", "on", "yes"), ("0", "false", "off", "no")


class ParamError(ValueError):
    """A ``--param`` item is not NAME=VALUE with a known NAME and a value in its range."""


@dataclass(frozen=True)
class Param:
    """One overridable value: how to read it and what it may be."""

    name: str
    kind: type  # int, float, bool or str
    unit: str = ""  # SI unit of the value ("" for counts, factors, choices)
    low: float | None = None  # inclusive physical range
    high: float | None = None
    choices: tuple[Any, ...] = ()
    help: str = ""

    def parse(self, text: str) -> Any:
        try:
            if self.kind is bool:
                low = text.strip().lower()
                if low not in _TRUE + _FALSE:
                    raise ValueError
                value: Any = low in _TRUE
            else:
                value = self.kind(text)
        except ValueError:
            raise ParamError(f"--param {self.name}={text!r}: expected a "
                             f"{self.kind.__name__}") from None
        if self.choices and value not in self.choices:
            raise ParamError(f"--param {self.name}={text}: expected one of {self._choices()}")
        if self.low is not None and self.high is not None and \
                not self.low <= value <= self.high:
            raise ParamError(f"--param {self.name}={text}: expected {self.low:g} to "
                             f"{self.high:g}")
        return value

    def describe(self) -> str:
        """``name=RANGE unit`` for help texts."""
        if self.choices:
            what = self._choices("|")
        elif self.kind is bool:
            what = "true|false"
        else:
            what = f"{self.low:g}..{self.high:g}"
        return f"{self.name}={what}" + (f" {self.unit}" if self.unit else "")

    def _choices(self, sep: str = ", ") -> str:
        return sep.join(f"{c:g}" if isinstance(c, float) else str(c) for c in self.choices)


def _field(name: str, kind: type, unit: str, help_text: str) -> Param:
    lo, hi = FIELD_RANGES[name]
    return Param(name, kind, unit, lo, hi, help=help_text)


#: --param names that change the scenario (ranges: :data:`plant.scenario.FIELD_RANGES`)
SCENARIO_PARAMS: dict[str, Param] = {p.name: p for p in (
    _field("gear", int, "", "gear engaged (1-3)"),
    Param("backlash", bool, help="model the driveshaft backlash"),
    _field("engine_speed_rpm", float, "rpm", "engine speed at the start"),
    _field("torque_from_nm", float, "N m", "engine torque before the event"),
    _field("torque_to_nm", float, "N m", "engine torque after the ramp"),
    _field("ramp_s", float, "s", "torque ramp time"),
    _field("event_s", float, "s", "when the ramp starts"),
    _field("duration_s", float, "s", "simulated time"),
    _field("grade_rad", float, "rad", "road gradient"),
)}
#: --param names that change the plant model; why each range, in the comment
MODEL_PARAMS: dict[str, Param] = {p.name: p for p in (
    # ideal to a slow hydraulic actuator (the paper's lag study: 0.1 s)
    Param("actuator_tau_s", float, "s", 0.0, 0.5, help="clamp actuator lag"),
    # +-50 % friction: worn or glazed facings; beyond it is another clutch
    Param("mu_scale", float, "", 0.5, 1.5, help="friction coefficient factor"),
    # the paper's 1400 kg Jetta from an empty small car to a loaded estate
    Param("mass_kg", float, "kg", 900.0, 2500.0, help="vehicle mass (the ECU keeps its "
          "nominal calibration)"),
    # the slip stiffness (Pacejka B) of worn, cold or winter tyres to a stiff summer tyre
    Param("tyre_stiffness_scale", float, "", 0.5, 1.5, help="tyre slip stiffness factor"),
    # sensing and transport delay of the ECU's inputs, up to two 10 ms periods; the in-process
    # loop only (on the rig the delay is the rig's own)
    Param("input_delay_s", float, "s", 0.0, 0.02, help="ECU input delay (--mil)"),
)}
PLANT_PARAMS: dict[str, Param] = {**SCENARIO_PARAMS, **MODEL_PARAMS}


def parse_items(items: Sequence[str], table: dict[str, Param]) -> dict[str, Any]:
    """``NAME=VALUE`` items read with ``table``; a :class:`ParamError` names the bad one."""
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or name not in table:
            raise ParamError(f"--param {item!r}: expected NAME=VALUE with NAME one of "
                             f"{', '.join(sorted(table))}")
        out[name] = table[name].parse(text)
    return out
