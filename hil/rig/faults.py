"""Fault injection on the bus path, and the fault catalogue behind ``hil faults``.

A :class:`FaultyBus` wraps the sending side of a node's python-can bus: every frame a node
sends passes through its faults before it reaches the real bus. A fault is written

    MESSAGE:KIND[:SIGNAL=RAW][@T1-T2][~P]

``T1-T2`` the simulation-time window (s; default the whole run), ``~P`` a probability per
frame in % (seeded, reproducible). Kinds: ``drop``, ``delay`` (held back one frame), ``repeat``
(sent twice), ``reorder`` (swapped with the next frame of that message), ``corrupt`` (one bit
flipped, CRC left wrong), ``corrupt_crc`` (one bit flipped, CRC recomputed: only SecOC or a
range check can tell), ``freeze`` (alive counter frozen, CRC recomputed), ``stick`` (SIGNAL held
at RAW), ``invalid`` (SIGNAL at its "signal invalid" raw value), ``range`` (SIGNAL at the top
of its bit field, beyond its DBC range). ``babble`` floods MESSAGE's ID (any ID, e.g.
``0x000``) ten times per frame the node sends, from the same node.

Limits: injects on the single-threaded lock-step rig over ``virtual`` (``hil run S --lockstep
-i virtual --fault ...``); process faults (killing a node) are the rig's own tests.
"""

from __future__ import annotations

import random
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import can

from dbc.e2e import protect
from dbc.network import Network, load_network
from hil.errors import UsageError

__all__ = ["Fault", "FaultyBus", "parse_fault"]

KINDS = ("drop", "delay", "repeat", "reorder", "corrupt", "corrupt_crc", "freeze", "stick",
         "invalid", "range", "babble")
_SPEC = re.compile(r"^(?P<msg>[A-Za-z0-9_]+):(?P<kind>[a-z_]+)(?::(?P<sig>[A-Za-z0-9_]+)="
                   r"(?P<val>-?\d+))?(?:@(?P<t1>[\d.]+)-(?P<t2>[\d.]+))?(?:~(?P<p>[\d.]+))?$")


@dataclass(frozen=True)
class Fault:
    message: str
    kind: str
    signal: str | None = None
    value: int | None = None
    t1: float = 0.0
    t2: float = float("inf")
    percent: float = 100.0

    def active(self, t: float) -> bool:
        return self.t1 <= t < self.t2


def parse_fault(text: str, net: Network | None = None) -> Fault:
    """A fault from its written form; one clear error if it is not one."""
    net = net or load_network()
    m = _SPEC.match(text.strip())
    if not m:
        raise UsageError(f"--fault {text!r}: expected MESSAGE:KIND[:SIGNAL=RAW][@T1-T2][~P]")
    kind = m["kind"]
    if kind not in KINDS:
        raise UsageError(f"--fault {text!r}: kind {kind!r}, expected one of {', '.join(KINDS)}")
    msg = m["msg"]
    if kind != "babble" and msg not in net.messages:
        raise UsageError(f"--fault {text!r}: message {msg!r} is not in the DBC")
    sig = m["sig"]
    if kind in ("stick", "invalid", "range"):
        if sig is None and kind == "stick":
            raise UsageError(f"--fault {text!r}: stick needs :SIGNAL=RAW")
        if sig is None:
            raise UsageError(f"--fault {text!r}: {kind} needs :SIGNAL=0 (the value is ignored)")
        if sig not in net.spec(msg).signals:
            raise UsageError(f"--fault {text!r}: {msg} has no signal {sig!r}")
    return Fault(msg, kind, sig, int(m["val"]) if m["val"] else None,
                 float(m["t1"]) if m["t1"] else 0.0,
                 float(m["t2"]) if m["t2"] else float("inf"),
                 float(m["p"]) if m["p"] else 100.0)


@dataclass
class FaultStats:
    dropped: int = 0
    altered: int = 0
    extra: int = 0
    by_fault: dict[str, int] = field(default_factory=dict)


class FaultyBus(can.BusABC):
    """A python-can bus whose sends pass through faults; receives are the inner bus's."""

    def __init__(self, inner: can.BusABC, faults: Sequence[Fault], clock: Callable[[], float],
                 network: Network | None = None, seed: int = 20261214) -> None:
        self.inner = inner
        self.faults = list(faults)
        self.clock = clock
        self.net = network or load_network()
        self.rng = random.Random(seed)
        self.stats = FaultStats()
        self._held: dict[str, can.Message] = {}
        self._last_counter: dict[str, int] = {}
        self.channel_info = f"faults on {inner.channel_info}"
        super().__init__(channel="faults")

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.inner.recv(timeout), False

    def shutdown(self) -> None:
        """Shut the wrapper and the bus it wraps (python-can's shutdown is idempotent)."""
        super().shutdown()
        self.inner.shutdown()

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        spec = self.net.by_id.get(msg.arbitration_id)
        name = spec.name if spec else None
        out = [msg]
        t = self.clock()
        for f in self.faults:
            if f.kind == "babble" and f.active(t):
                fid = int(f.message, 0) if f.message.startswith("0x") else (
                    self.net.spec(f.message).frame_id)
                junk = [can.Message(arbitration_id=fid, data=bytes(8), is_extended_id=False)
                        for _ in range(10)]
                self.stats.extra += len(junk)
                out = junk + out
                continue
            if f.message != name or not f.active(t) or (
                    f.percent < 100.0 and self.rng.uniform(0, 100) >= f.percent):
                continue
            self.stats.by_fault[f"{f.message}:{f.kind}"] = \
                self.stats.by_fault.get(f"{f.message}:{f.kind}", 0) + 1
            out = self._apply(f, out, name)
        for m in out:
            self.inner.send(m, timeout)

    def _apply(self, f: Fault, frames: list[can.Message], name: str) -> list[can.Message]:
        spec = self.net.spec(name)
        target = frames[-1]
        rest = frames[:-1]
        if f.kind == "drop":
            self.stats.dropped += 1
            return rest
        if f.kind == "delay":
            held = self._held.pop(name, None)
            self._held[name] = target
            return rest + ([held] if held is not None else [])
        if f.kind == "reorder":
            held = self._held.pop(name, None)
            if held is None:
                self._held[name] = target
                return rest
            return rest + [target, held]
        if f.kind == "repeat":
            self.stats.extra += 1
            return frames + [target]
        data = bytearray(target.data)
        if f.kind in ("corrupt", "corrupt_crc"):
            bit = self.rng.randrange(8, len(data) * 8) if len(data) > 1 else 0
            data[bit // 8] ^= 1 << (bit % 8)
        elif f.kind == "freeze":
            counter = self._last_counter.setdefault(name, data[1] & 0x0F)
            data[1] = (data[1] & 0xF0) | counter
        elif f.kind in ("stick", "invalid", "range"):
            sig = spec.signals[f.signal or ""]
            raw = f.value if f.kind == "stick" else (
                sig.invalid_raw if f.kind == "invalid" and sig.invalid_raw is not None
                else sig.raw_max)
            msg = self.net.cantools_by_id[spec.frame_id]
            values = msg.decode(bytes(data), scaling=False, decode_choices=False)
            values[f.signal] = raw  # type: ignore[index,assignment]
            data = bytearray(msg.encode(values, scaling=False, strict=False))
        if spec.e2e is not None and f.kind != "corrupt":
            # keep the frame E2E-valid so only the value is wrong
            protect(data, spec.e2e.data_id, data[1] & 0x0F, spec.e2e.covered or None)
        if f.kind != "freeze":
            self._last_counter[name] = data[1] & 0x0F
        self.stats.altered += 1
        return rest + [can.Message(arbitration_id=target.arbitration_id, data=data,
                                   is_extended_id=False)]
