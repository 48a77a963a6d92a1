"""Encoding and decoding with the DBC's layout, with E2E and SecOC on the way out and in.

One rounding rule from physical to raw on every node: **round half up**, ``floor(x + 0.5)``
(opendbc's rule; cantools' Python encoder rounds half to even and its generated C truncates, so
we convert ourselves and pack raw integers). Payloads are packed with cantools' layout of each
frame, precompiled (:mod:`dbc.packing`; bit-identical to cantools' own encode and decode).
Physical values outside a signal's DBC
range raise :class:`EncodeError` on the sending side; on the receiving side nothing raises:
:class:`Receiver` counts unknown IDs, wrong lengths, E2E failures and out-of-range or "invalid"
signal values, and exposes per-signal validity for the ECU core.

SecOC is a layer of the codec like E2E, applied to every message whose DBC attributes declare
it (:class:`dbc.secoc.SecOCConfig`): given a :class:`SecOCSender`, the transmitter secures
each such frame after its E2E fields; given a :class:`SecOCReceiver`, the receiver verifies it
after its E2E check, and a frame that is not authentic leaves its message invalid (its values
are kept for the record, as a real ECU's diagnostics would). It also listens to each secured
message's sync message and hands the sender's freshness hints to the verifier.

Limits: standard 11-bit IDs, classic CAN (the DBC has no FD frames); one receive state per
message ID (a second sender of the same ID is indistinguishable, as on a real bus).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import can

from dbc.e2e import COUNTER_MODULO, E2EChecker, E2EStatus, protect
from dbc.ids import IntrusionDetector
from dbc.network import MessageSpec, Network, SignalSpec
from dbc.packing import Packer
from dbc.secoc import SecOCReceiver, SecOCSender, SecOCStatus

__all__ = ["CodecError", "EncodeError", "FrameData", "Receiver", "RxResult", "Transmitter",
           "phys_to_raw", "raw_to_phys", "rounded_raw"]


_HALF_TOLERANCE_LSB = 1e-9


class CodecError(Exception):
    """Base of the codec's errors."""


class EncodeError(CodecError, ValueError):
    """A value to send does not fit its signal."""


def phys_to_raw(sig: SignalSpec, value: float) -> int:
    """Physical to raw, rounding half up; raises :class:`EncodeError` out of the DBC range."""
    if not (sig.minimum - 1e-9 <= value <= sig.maximum + 1e-9) or math.isnan(value):
        raise EncodeError(f"signal {sig.name} = {value} {sig.unit}: expected "
                          f"{sig.minimum} to {sig.maximum}")
    return rounded_raw(value, sig.offset, sig.scale)


def rounded_raw(value: float, offset: float, scale: float) -> int:
    """The rounding rule itself, on a value already known to be in range: round half up."""
    # +1e-9 LSB: a decimal half such as -99.95 Nm is 0.49999999999997 LSB in binary floating
    # point; it is meant as a half and rounds up like every other half.
    return math.floor((value - offset) / scale + 0.5 + _HALF_TOLERANCE_LSB)


def raw_to_phys(sig: SignalSpec, raw: int) -> float:
    """Raw to physical with the DBC's scale and offset (the one place it is written)."""
    return raw * sig.scale + sig.offset


class Transmitter:
    """Builds the frames one node sends: E2E counter and CRC filled just before sending, then
    SecOC's freshness and MAC where the DBC declares them and ``secoc`` is given (without it
    a secured frame goes out with zero MAC bits: unauthenticated)."""

    def __init__(self, network: Network, secoc: SecOCSender | None = None) -> None:
        self.network = network
        self.secoc = secoc
        self.counters: dict[str, int] = {}
        self._tables: dict[str, _TxTable] = {}

    def _table(self, name: str) -> _TxTable:
        table = self._tables.get(name)
        if table is None:
            spec = self.network.spec(name)
            table = self._tables[name] = _TxTable(
                spec, {n: (sig.raw_min, sig.raw_max) for n, sig in spec.signals.items()},
                self.network.packers[spec.frame_id])
        return table

    def encode(self, name: str, values: Mapping[str, float], *, raw: bool = False) -> bytes:
        """The bytes of message ``name``. ``values`` are physical (or raw with ``raw=True``);
        missing signals are 0 raw; the E2E counter and CRC are the transmitter's."""
        spec, raw_bounds, packer = self._table(name)
        raw_values: dict[str, int] = {}
        for sig_name, v in values.items():
            bounds = raw_bounds.get(sig_name)
            if bounds is None:
                unknown = set(values) - set(spec.signals)
                raise EncodeError(f"message {name}: unknown signal(s) "
                                  f"{', '.join(sorted(unknown))}")
            if raw:
                iv = v if type(v) is int else int(v)
                if iv != v or not bounds[0] <= iv <= bounds[1]:
                    raise EncodeError(f"signal {sig_name} raw = {v}: expected an integer "
                                      f"{bounds[0]} to {bounds[1]}")
            else:
                iv = phys_to_raw(spec.signals[sig_name], float(v))
            raw_values[sig_name] = iv
        data = bytearray(packer.pack(raw_values))  # missing signals are 0
        if spec.e2e is not None:
            counter = (self.counters.get(name, -1) + 1) % COUNTER_MODULO
            self.counters[name] = counter
            protect(data, spec.e2e.data_id, counter, spec.e2e.covered or None)
        if spec.secoc is not None and self.secoc is not None and \
                spec.secoc.crypto_message is None:
            return self.secoc.secure(spec.secoc, bytes(data))
        return bytes(data)

    def frames(self, name: str, values: Mapping[str, float], *, raw: bool = False
               ) -> list[can.Message]:
        """The frames that carry message ``name``: the message, and for a message whose MAC
        travels separately (``SecOCCryptoMessage``) its cryptographic PDU right after it."""
        msg = self.message(name, values, raw=raw)
        lay = self.network.spec(name).secoc
        if lay is None or lay.crypto_message is None or self.secoc is None:
            return [msg]
        crypto = self.secoc.authenticate(lay, bytes(msg.data), self.counters.get(name, 0))
        return [msg, can.Message(arbitration_id=self.network.spec(lay.crypto_message).frame_id,
                                 data=FrameData(crypto), is_extended_id=False)]

    def freshness_hints(self, names: Iterable[str]) -> dict[str, dict[str, int]]:
        """The sync messages (raw values) that let a receiver rebuild the freshness of the
        secured messages among ``names``; empty without a SecOC sender."""
        out: dict[str, dict[str, int]] = {}
        for name in names:
            lay = self.network.spec(name).secoc
            if lay is not None and self.secoc is not None:
                out[lay.sync_message] = {lay.sync_signal: self.secoc.sync_value(lay)}
        return out

    def message(self, name: str, values: Mapping[str, float], *, raw: bool = False
                ) -> can.Message:
        """:meth:`encode` as a python-can message with the message's standard ID."""
        return can.Message(arbitration_id=self.network.spec(name).frame_id,
                           data=FrameData(self.encode(name, values, raw=raw)),
                           is_extended_id=False)


class FrameData(bytearray):
    """A frame's payload that deep-copies as fast as a plain copy. python-can's ``virtual``
    bus deep-copies every frame once per receiver, and ``copy.deepcopy`` of a plain
    ``bytearray`` takes the generic reduce/reconstruct path: half of the copy's cost.
    ``can.Message`` keeps a ``bytearray`` (subclass) as given, so the copy finds this."""

    __slots__ = ()

    def __deepcopy__(self, memo: dict[int, object]) -> bytearray:
        return bytearray(self)


class _TxTable(NamedTuple):
    """What encoding one message needs, looked up once per transmitter."""

    spec: MessageSpec
    raw_bounds: dict[str, tuple[int, int]]  # the bit field's raw range per signal
    packer: Packer


@dataclass
class RxResult:
    """What one received frame was."""

    name: str | None  # None: unknown ID
    status: E2EStatus | None  # None: not E2E protected (harness frames) or unknown
    accepted: bool  # decoded and stored as the latest value
    secoc: SecOCStatus | None = None  # None: not secured, not verified, or E2E failed first
    pending: bool = False  # an authentic PDU held until its cryptographic PDU verifies it


@dataclass
class _RxState:
    spec: MessageSpec
    checker: E2EChecker | None
    raw: dict[str, int] = field(default_factory=dict)
    authentic: bool = True  # a secured message: the latest frame verified
    pending: tuple[bytes, float] | None = None  # authentic PDU awaiting its crypto PDU


class Receiver:
    """Receive side of one node for the messages it listens to (and, with ``secoc``, the
    sync messages of the secured ones). Never raises on a frame."""

    def __init__(self, network: Network, names: Iterable[str],
                 secoc: SecOCReceiver | None = None,
                 ids: IntrusionDetector | None = None) -> None:
        """``ids``: keyless intrusion detection; a message it suspects is not valid."""
        self.network = network
        self.secoc = secoc
        self.ids = ids
        self.states: dict[int, _RxState] = {}
        self._hint_signal: dict[int, str] = {}  # sync message ID -> its freshness signal
        self._crypto_of: dict[int, int] = {}  # crypto PDU ID -> its authentic PDU's ID
        names = list(names)
        for name in list(names):
            lay = network.spec(name).secoc
            if lay is not None and lay.crypto_message is not None:
                self._crypto_of[network.spec(lay.crypto_message).frame_id] = \
                    network.spec(name).frame_id
                names.append(lay.crypto_message)  # heard, verified or (without a key) ignored
            if lay is not None and secoc is not None:
                self._hint_signal[network.spec(lay.sync_message).frame_id] = lay.sync_signal
                if lay.sync_message not in names:
                    names.append(lay.sync_message)
        for name in names:
            spec = network.spec(name)
            checker = E2EChecker(spec.e2e) if spec.e2e is not None else None
            verified = spec.secoc is not None and secoc is not None
            self.states[spec.frame_id] = _RxState(spec, checker, authentic=not verified)
        self.unknown_frames = 0
        self.out_of_range: dict[str, int] = {}

    def receive(self, frame_id: int, data: bytes, now_s: float) -> RxResult:
        """Check and decode one frame received at ``now_s``."""
        st = self.states.get(frame_id)
        if st is None:
            self.unknown_frames += 1
            return RxResult(None, None, False)
        spec = st.spec
        data = bytes(data)  # one copy, whatever the caller holds
        if self.ids is not None:
            self.ids.on_frame(frame_id, data)
        if frame_id in self._crypto_of:
            return self._receive_crypto(frame_id, data, now_s)
        lay = spec.secoc
        if lay is not None and lay.crypto_message is not None and self.secoc is not None:
            if len(data) != spec.length:
                self.unknown_frames += 1
                return RxResult(spec.name, E2EStatus.WRONG_LENGTH, False)
            st.pending = (data, now_s)  # used once its cryptographic PDU verifies it
            return RxResult(spec.name, None, False, pending=True)
        return self._accept(st, data, now_s)

    def _receive_crypto(self, frame_id: int, data: bytes, now_s: float) -> RxResult:
        """A cryptographic PDU: verify the authentic PDU it follows, then check and use it."""
        auth = self.states[self._crypto_of[frame_id]]
        if self.secoc is None:  # no key: nothing to verify with
            return RxResult(self.states[frame_id].spec.name, None, True)
        lay = auth.spec.secoc
        assert lay is not None  # only secured messages have a cryptographic PDU
        pending, auth.pending = auth.pending, None
        link = -1
        if pending is not None and auth.spec.counter_signal is not None:
            try:
                link = self.network.packers[auth.spec.frame_id].unpack(pending[0])[
                    auth.spec.counter_signal]
            except Exception:  # noqa: BLE001 - a frame must never crash a node
                link = -1
        verdict = self.secoc.check_crypto(lay, None if pending is None else pending[0], data,
                                          link, now_s)
        if verdict is SecOCStatus.UNPAIRED:  # a loss, not a forgery: E2E times it out
            return RxResult(auth.spec.name, None, False, verdict)
        if verdict is not SecOCStatus.AUTHENTIC or pending is None:
            auth.authentic = False
            return RxResult(auth.spec.name, None, False, verdict)
        auth.authentic = True
        res = self._accept(auth, pending[0], pending[1])
        return RxResult(res.name, res.status, res.accepted, verdict)

    def _accept(self, st: _RxState, data: bytes, now_s: float) -> RxResult:
        """E2E check, decode and (for an in-payload secured frame) verification."""
        spec = st.spec
        frame_id = spec.frame_id
        if st.checker is not None:
            status = st.checker.check(data, now_s)
            if status not in (E2EStatus.OK, E2EStatus.OK_SOME_LOST):
                return RxResult(spec.name, status, False)
        elif len(data) != spec.length:
            self.unknown_frames += 1
            return RxResult(spec.name, E2EStatus.WRONG_LENGTH, False)
        else:
            status = None
        try:
            st.raw = self.network.packers[frame_id].unpack(data)
        except Exception:  # noqa: BLE001 - a frame must never crash a node
            self.unknown_frames += 1
            return RxResult(spec.name, status, False)
        if self.secoc is None:
            return RxResult(spec.name, status, True)
        hint = self._hint_signal.get(frame_id)
        if hint is not None:
            self.secoc.sync(spec.name, st.raw[hint])
        if spec.secoc is None or spec.secoc.crypto_message is not None:
            return RxResult(spec.name, status, True)
        verdict = self.secoc.check(spec.secoc, data, now_s)
        st.authentic = verdict is SecOCStatus.AUTHENTIC
        return RxResult(spec.name, status, True, verdict)

    def poll(self, now_s: float) -> None:
        """Advance time: timeouts."""
        for st in self.states.values():
            if st.checker is not None:
                st.checker.poll(now_s)

    def checker(self, name: str) -> E2EChecker | None:
        return self.states[self.network.spec(name).frame_id].checker

    def message_valid(self, name: str) -> bool:
        """The latest frame arrived in time, passed E2E and (if secured) verified, and no
        intrusion is suspected."""
        st = self.states[self.network.spec(name).frame_id]
        if self.ids is not None and self.ids.suspect(st.spec.frame_id):
            return False
        if st.checker is None:
            return bool(st.raw) and st.authentic
        return st.checker.valid and st.authentic

    def raw(self, name: str) -> dict[str, int]:
        """Latest accepted raw values of ``name`` (empty before the first)."""
        return self.states[self.network.spec(name).frame_id].raw

    def signals(self, name: str) -> tuple[dict[str, int], dict[str, bool]]:
        """Every signal of ``name`` at once: (raw values, validity), as :meth:`signal` gives
        them one by one (raw 0 and invalid before the first frame). Read-only: the raw dict
        is the receiver's own."""
        st = self.states[self.network.spec(name).frame_id]
        if not st.raw or not self.message_valid(name):
            return ({sig: st.raw.get(sig, 0) for sig in st.spec.signals},
                    dict.fromkeys(st.spec.signals, False))
        valid = {sig_name: self._value_valid(sig, st.raw[sig_name])
                 for sig_name, sig in st.spec.signals.items()}
        return st.raw, valid  # a new frame replaces st.raw, never changes it

    def signal(self, name: str, signal: str) -> tuple[int, bool]:
        """(raw value, valid): valid when the message is valid and the value is neither the
        signal's "invalid" value nor outside its DBC range."""
        st = self.states[self.network.spec(name).frame_id]
        raw = st.raw.get(signal)
        if raw is None or not self.message_valid(name):
            return (0 if raw is None else raw), False
        return raw, self._value_valid(st.spec.signals[signal], raw)

    def _value_valid(self, sig: SignalSpec, raw: int) -> bool:
        """Neither the signal's "invalid" value nor outside its DBC range (counted)."""
        if sig.invalid_raw is not None and raw == sig.invalid_raw:
            return False
        phys = raw_to_phys(sig, raw)
        if not sig.minimum - 1e-9 <= phys <= sig.maximum + 1e-9:
            self.out_of_range[sig.name] = self.out_of_range.get(sig.name, 0) + 1
            return False
        return True
