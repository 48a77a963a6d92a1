"""The ECU's memory as XCP and the A2L file see it: measurements and calibration values at fixed
addresses, little-endian, each with its type, unit and conversion.

* **Measurements** (``0x00010000``): every signal the ECU sends (its DBC raw value: the DBC
  gives the type, the scaling and the unit) and the core state a calibration engineer watches
  (integrator, torque command, the actuator's response sums, ...), refreshed after each step.
* **Characteristics** (``0x00020000``): every integer of :class:`~ecu.calibration.Calibration`,
  ``int32`` each, in field order; the gear table at ``0x00030000 + 0x100 * index``. A
  DOWNLOAD is checked against :mod:`ecu.limits` as a whole calibration and staged: the node
  applies it between two steps (:meth:`XcpMemory.take_pending`). The values that size the
  core's histories, and each gear's number, cannot change while it runs.

Pure: the node writes the step's values in with :meth:`XcpMemory.update`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, fields, replace
from typing import Any

from dbc.network import Network
from ecu.calibration import Calibration, CalibrationError, GearCal
from ecu.core import EcuOutputs
from ecu.io import outputs_to_raw
from ecu.limits import LIMITS
from ecu.state import EcuState
from ecu.xcp_codes import ERR

__all__ = ["CHARACTERISTIC_BASE", "GEAR_BASE", "MEASUREMENT_BASE", "Characteristic",
           "Measurement", "XcpMemory", "characteristics", "measurements"]

MEASUREMENT_BASE = 0x0001_0000
CHARACTERISTIC_BASE = 0x0002_0000
GEAR_BASE = 0x0003_0000
GEAR_STRIDE = 0x100
#: sizing the core's histories or naming a gear: fixed while the ECU runs
READ_ONLY = frozenset({"task_period_us", "accel_window_steps", "pedal_window_steps",
                       "debounce_steps", "gear"})

#: core state worth watching: (field, unit, factor to the unit, what it is)
STATE_MEASUREMENTS = (
    ("integ", "", 1.0, "integrator (uN m, or 1e-5 rad/s for the gain-after form)"),
    ("tc_unm", "N m", 1e-6, "clutch torque capacity commanded"),
    ("clamp_raw", "N", 0.1, "clamp-force target before the servo"),
    ("event_steps", "", 1.0, "periods since the event began"),
    ("reengage_du", "rad/s^2", 1e-3, "re-engagement's extra desired acceleration"),
    ("clamp_moved_raw", "N", 0.1, "actuator response sum: how far the force moved"),
    ("clamp_lag_raw", "N", 0.1, "actuator response sum: the errors that drove it"),
    ("friction_scale_q12", "", 1.0 / 4096, "mu_c / the clutch friction learnt (1: as calibrated)"),
    ("event_tf_cnm", "N m", 0.01, "engine torque before the event (its step sets the control)"),
)


@dataclass(frozen=True)
class Measurement:
    """One measured value: where it is, its C type, and raw -> physical (phys = raw * factor
    + offset)."""

    name: str
    address: int
    size: int  # bytes: 1, 2 or 4
    signed: bool
    factor: float
    offset: float
    unit: str
    description: str
    source: tuple[str, str]  # ("frame", message.signal) or ("state", field)

    @property
    def raw_range(self) -> tuple[int, int]:
        """The smallest and largest raw value its type holds."""
        bits = 8 * self.size
        return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if self.signed else \
            (0, (1 << bits) - 1)


@dataclass(frozen=True)
class Characteristic:
    """One calibration value (int32): the field it sets, and its accepted range."""

    name: str
    address: int
    field: str
    gear_index: int | None  # None: a scalar of Calibration
    low: int
    high: int
    writable: bool


def _size(bits: int) -> int:
    return 1 if bits <= 8 else 2 if bits <= 16 else 4


def measurements(net: Network) -> tuple[Measurement, ...]:
    """The measurement table, in address order (each value aligned to its size)."""
    out: list[Measurement] = []
    address = MEASUREMENT_BASE
    sample = outputs_to_raw(EcuOutputs(*([0] * len(EcuOutputs._fields))))
    entries = []
    for message, signals in sample.items():
        for signal in signals:
            spec = net.spec(message).signals[signal]
            entries.append((signal, _size(spec.length), spec.is_signed, spec.scale, spec.offset,
                            spec.unit, f"{message}.{signal} as sent", ("frame",
                                                                       f"{message}.{signal}")))
    for name, unit, factor, why in STATE_MEASUREMENTS:
        entries.append((f"state_{name}", 4, True, factor, 0.0, unit, why, ("state", name)))
    for name, size, signed, factor, offset, unit, why, source in sorted(
            entries, key=lambda e: -e[1]):  # widest first: every value aligned
        out.append(Measurement(name, address, size, signed, factor, offset, unit, why, source))
        address += size
    return tuple(out)


def characteristics(cal: Calibration) -> tuple[Characteristic, ...]:
    """The characteristic table: every integer field, then each gear's."""
    out = []
    scalars = [f.name for f in fields(cal) if isinstance(getattr(cal, f.name), int)
               and not isinstance(getattr(cal, f.name), bool)]
    for i, name in enumerate(scalars):
        low, high = LIMITS.get(name, (-(1 << 31), (1 << 31) - 1, ""))[:2]
        out.append(Characteristic(name, CHARACTERISTIC_BASE + 4 * i, name, None, low, high,
                                  name not in READ_ONLY))
    gear_fields = [f.name for f in fields(GearCal)]
    for g, gear in enumerate(cal.gears):
        for j, name in enumerate(gear_fields):
            low, high = LIMITS.get(f"gear.{name}", (-(1 << 31), (1 << 31) - 1, ""))[:2]
            out.append(Characteristic(f"gear{gear.gear}_{name}",
                                      GEAR_BASE + GEAR_STRIDE * g + 4 * j, name, g, low, high,
                                      name not in READ_ONLY))
    return tuple(out)


class XcpMemory:
    """The address space of one running ECU (see the module's docstring)."""

    def __init__(self, cal: Calibration, net: Network) -> None:
        self.cal = cal
        self.pending: Calibration | None = None
        self.meas = measurements(net)
        self.chars = characteristics(cal)
        self._by_address = {c.address: c for c in self.chars}
        self._image = bytearray(sum(m.size for m in self.meas))
        self._meas_end = MEASUREMENT_BASE + len(self._image)
        # the whole image in one pack: the values in address order, each clamped to its type
        self._format = "<" + "".join({1: "b", 2: "h", 4: "i"}[m.size] if m.signed else
                                     {1: "B", 2: "H", 4: "I"}[m.size] for m in self.meas)
        self._ranges = [m.raw_range for m in self.meas]
        self._sources = [tuple(m.source[1].split(".")) for m in self.meas]

    def update(self, raw: dict[str, dict[str, int]], state: EcuState | Any) -> None:
        """The step's values, written in after it (what DAQ samples and UPLOAD reads): ``raw``
        the frames' raw values as sent (``ecu.io.outputs_to_raw``), ``state`` anything with
        the state's fields as attributes (a core's ``state_view``)."""
        values = [raw[src[0]][src[1]] if len(src) == 2 else getattr(state, src[0])
                  for src in self._sources]
        struct.pack_into(self._format, self._image, 0,
                         *[min(max(int(v), lo), hi) for v, (lo, hi) in
                           zip(values, self._ranges, strict=True)])

    def _current(self) -> Calibration:
        return self.pending or self.cal

    def read(self, address: int, length: int) -> bytes | None:
        if MEASUREMENT_BASE <= address and address + length <= self._meas_end:
            off = address - MEASUREMENT_BASE
            return bytes(self._image[off:off + length])
        out = bytearray()
        cal = self._current()
        for a in range(address - address % 4, address + length, 4):
            c = self._by_address.get(a)
            if c is None:
                return None
            out += struct.pack("<i", _value(cal, c))
        skip = address % 4
        return bytes(out[skip:skip + length])

    def write(self, address: int, data: bytes) -> int:
        if address % 4 or len(data) % 4 or not data:
            return ERR["OUT_OF_RANGE"]  # whole int32 values only
        changes: dict[str, int] = {}
        gears = list(self._current().gears)
        for k in range(0, len(data), 4):
            c = self._by_address.get(address + k)
            if c is None:
                return ERR["ACCESS_DENIED"]
            if not c.writable:
                return ERR["WRITE_PROTECTED"]
            value = struct.unpack_from("<i", data, k)[0]
            if c.gear_index is None:
                changes[c.field] = value
            else:
                gears[c.gear_index] = _with(gears[c.gear_index], c.field, value)
        try:
            self.pending = self._current().with_changes(gears=tuple(gears), **changes)
        except (CalibrationError, ValueError):
            return ERR["OUT_OF_RANGE"]
        return 0

    def take_pending(self) -> Calibration | None:
        """The calibration downloaded since the last call (None: no change); from now on it
        is the one in force."""
        cal, self.pending = self.pending, None
        if cal is not None:
            self.cal = cal
        return cal


def _value(cal: Calibration, c: Characteristic) -> int:
    return getattr(cal, c.field) if c.gear_index is None else getattr(cal.gears[c.gear_index],
                                                                      c.field)


def _with(gear: GearCal, name: str, value: int) -> GearCal:
    return replace(gear, **{name: value})
