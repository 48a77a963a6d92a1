"""Which ECU core runs: the Python core (``ecu.core``, the executable specification) or its C
twin (``ecu.ccore``), behind one interface: ``core.step(inputs) -> outputs`` and
``core.state``. The choice is ``ANTISHUFFLE_ECU_CORE`` (``python`` default, or ``c``), which
every process a command starts inherits; ``hil ... --ecu-core`` and ``python -m ecu --core``
set it."""

from __future__ import annotations

import os
from typing import Any, Protocol

from ecu import ccore
from ecu.calibration import Calibration
from ecu.core import EcuInputs, EcuOutputs, EcuState, initial_state, step

__all__ = ["CORES", "ENV_VAR", "Core", "PythonCore", "core_choice", "make_core"]

ENV_VAR = "ANTISHUFFLE_ECU_CORE"
CORES = ("python", "c")


class Core(Protocol):
    name: str

    def step(self, x: EcuInputs) -> EcuOutputs: ...

    def set_calibration(self, cal: Calibration) -> None: ...

    @property
    def state(self) -> EcuState: ...

    @property
    def state_view(self) -> Any: ...


class PythonCore:
    """The Python core with its state."""

    name = "python"

    def __init__(self, cal: Calibration) -> None:
        self.cal = cal
        self._state = initial_state(cal)

    def step(self, x: EcuInputs) -> EcuOutputs:
        self._state, out = step(self._state, x, self.cal)
        return out

    def set_calibration(self, cal: Calibration) -> None:
        """From the next step on (XCP), the state carrying on: ``cal`` must size the
        histories as the old one did (``ecu.xcp_memory.READ_ONLY``)."""
        self.cal = cal

    @property
    def state(self) -> EcuState:
        return self._state

    @property
    def state_view(self) -> EcuState:
        """The state's scalar fields by attribute, without a copy (here: the state itself)."""
        return self._state


def core_choice(name: str | None = None) -> str:
    """``name``, else ``ANTISHUFFLE_ECU_CORE``, else ``python``; a bad name or a missing C
    core is one :class:`ValueError` naming it."""
    choice = name or os.environ.get(ENV_VAR) or "python"
    if choice not in CORES:
        source = "--ecu-core" if name else ENV_VAR
        raise ValueError(f"{source}={choice}: expected {' or '.join(CORES)}")
    if choice == "c" and not ccore.available():
        raise ValueError(f"ECU core c: {ccore.unavailable_reason()}")
    return choice


def make_core(cal: Calibration, name: str | None = None) -> PythonCore | ccore.CCore:
    """A fresh core (power-up state) of the chosen kind."""
    return ccore.CCore(cal) if core_choice(name) == "c" else PythonCore(cal)
