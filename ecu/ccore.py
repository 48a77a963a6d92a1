"""The C twin of the ECU core (``ecu/c/ecu_core.c``) behind the Python core's interface.

:func:`step` has :func:`ecu.core.step`'s signature and results (the back-to-back tests hold
them equal field for field); :class:`CCore` keeps the state in C between steps (the loop's
fast path). The extension ``ecu._ecu_c`` is built by ``pip install .`` (cffi, API mode);
without a compiler it is missing, :func:`available` says so and :func:`load` raises
:class:`CCoreUnavailableError` with the reason.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from ecu.calibration import Calibration
from ecu.core import EcuInputs, EcuOutputs, EcuState

__all__ = ["CCore", "CCoreUnavailableError", "available", "c_calibration", "load", "step",
           "unavailable_reason"]

_SKIP_CAL = ("gears", "vehicle")
_HISTORIES = {"wheel_hist": "n_wheel", "pedal_hist": "n_pedal", "torque_hist": "n_torque"}
_INPUTS = [f.name for f in fields(EcuInputs)]


class CCoreUnavailableError(RuntimeError):
    """The C core's extension is not built."""


def _import() -> tuple[Any, str]:
    try:
        from ecu import _ecu_c  # type: ignore[attr-defined]
    except ImportError as exc:
        return None, (f"the C core (ecu._ecu_c) is not built ({exc}): reinstall with a C "
                      f"compiler (gcc) present, `pip install .`")
    return _ecu_c, ""


_MODULE, _REASON = _import()


def available() -> bool:
    """True if the C core's extension is importable."""
    return _MODULE is not None


def unavailable_reason() -> str:
    """Why the C core is missing ("" if it is there)."""
    return _REASON


def load() -> Any:
    """The cffi module (``.ffi``, ``.lib``), or :class:`CCoreUnavailableError`."""
    if _MODULE is None:
        raise CCoreUnavailableError(_REASON)
    return _MODULE


def c_calibration(cal: Calibration, module: Any = None) -> Any:
    """A ``ecu_cal_t *`` holding ``cal`` (every field by name; gears in order)."""
    m = module or load()
    c = m.ffi.new("ecu_cal_t *")
    for f in fields(cal):
        if f.name not in _SKIP_CAL:
            setattr(c, f.name, getattr(cal, f.name))
    if len(cal.gears) > m.lib.ECU_GEARS_MAX:
        raise ValueError(f"calibration gears: {len(cal.gears)}, expected at most "
                         f"{m.lib.ECU_GEARS_MAX} for the C core")
    c.n_gears = len(cal.gears)
    for i, g in enumerate(cal.gears):
        for f in fields(g):
            setattr(c.gears[i], f.name, getattr(g, f.name))
    return c


def _c_state(st: EcuState, m: Any) -> Any:
    c = m.ffi.new("ecu_state_t *")
    for name in EcuState._fields:
        val = getattr(st, name)
        if isinstance(val, tuple):
            setattr(c, _HISTORIES[name], len(val))
            arr = getattr(c, name)
            for i, v in enumerate(val):
                arr[i] = v
        else:
            setattr(c, name, val)
    return c


def _py_state(c: Any) -> EcuState:
    values: dict[str, Any] = {}
    for name in EcuState._fields:
        if name in _HISTORIES:
            n = getattr(c, _HISTORIES[name])
            values[name] = tuple(getattr(c, name)[0:n])
        else:
            values[name] = getattr(c, name)
    return EcuState(**values)


def _c_inputs(x: EcuInputs, m: Any) -> Any:
    c = m.ffi.new("ecu_inputs_t *")
    for name in _INPUTS:
        setattr(c, name, getattr(x, name))
    return c


def _py_outputs(c: Any) -> EcuOutputs:
    return EcuOutputs(*(getattr(c, name) for name in EcuOutputs._fields))


def step(st: EcuState, x: EcuInputs, cal: Calibration) -> tuple[EcuState, EcuOutputs]:
    """:func:`ecu.core.step` computed by the C core (state converted both ways)."""
    m = load()
    cs = _c_state(st, m)
    out = m.ffi.new("ecu_outputs_t *")
    m.lib.ecu_step(cs, _c_inputs(x, m), c_calibration(cal, m), out)
    return _py_state(cs), _py_outputs(out)


class CCore:
    """The C core with its state kept in C: ``step(inputs) -> outputs`` once per period."""

    name = "c"

    def __init__(self, cal: Calibration) -> None:
        self._m = load()
        self._cal = c_calibration(cal, self._m)
        self._state = self._m.ffi.new("ecu_state_t *")
        if not self._m.lib.ecu_init(self._state, self._cal):
            raise ValueError("calibration: its windows do not fit the C core's histories")
        self._in = self._m.ffi.new("ecu_inputs_t *")
        self._out = self._m.ffi.new("ecu_outputs_t *")

    def step(self, x: EcuInputs) -> EcuOutputs:
        c = self._in
        for name in _INPUTS:
            setattr(c, name, getattr(x, name))
        self._m.lib.ecu_step(self._state, c, self._cal, self._out)
        return _py_outputs(self._out)

    def set_calibration(self, cal: Calibration) -> None:
        """From the next step on (XCP), the state carrying on: ``cal`` must size the
        histories as the old one did (``ecu.xcp_memory.READ_ONLY``)."""
        self._cal = c_calibration(cal, self._m)

    @property
    def state(self) -> EcuState:
        """The state now, as the Python core's :class:`~ecu.core.EcuState`."""
        return _py_state(self._state)

    @property
    def state_view(self) -> Any:
        """The live ``ecu_state_t``: its scalar fields by attribute, named as
        :class:`~ecu.core.EcuState`'s, without converting the whole state (read only)."""
        return self._state
