"""The powertrain network as data: the DBC file loaded once into per-message rule tables.

Everything a node needs to know about a frame (ID, length, cycle time, sender, receivers, which
signal is the E2E counter and which the CRC, the Data ID, the timeout, each signal's scaling and
"invalid" raw value, the SecOC layout) is read from ``powertrain.dbc`` here; no other module
hard-codes an ID. The E2E declarations are custom DBC attributes (``E2EProfile``,
``E2EDataID``, ``E2ECounterSignal``, ``E2ECrcSignal``, ``E2ETimeoutCycles``,
``E2EMaxDeltaCounter``), the SecOC ones likewise (``SecOCDataID``, ``SecOCPayloadLength``,
``SecOCFreshnessBits``, ``SecOCFreshnessTxBits``, ``SecOCAuthTxBits``, ``SecOCSyncMessage``,
and for a MAC in a separate frame ``SecOCCryptoMessage`` and ``SecOCMessageLinkBits``),
so any DBC tool shows them and the codec finds them generically. ``SigInvalidRaw`` marks a signal's
"signal invalid" raw value; ``HarnessFrame`` marks rig-only frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path

import cantools
from cantools.database.can import Database, Message

from dbc.e2e import E2EConfig
from dbc.packing import Packer, packer_for
from dbc.secoc import SecOCConfig

__all__ = ["DBC_PATH", "MessageSpec", "Network", "SignalSpec", "load_network"]

DBC_PATH = Path(str(resources.files("dbc") / "powertrain.dbc"))


@dataclass(frozen=True)
class SignalSpec:
    """One signal's scaling and limits; raw limits are those of its bit field."""

    name: str
    scale: float
    offset: float
    minimum: float  # physical, from the DBC
    maximum: float
    unit: str
    length: int
    is_signed: bool
    invalid_raw: int | None  # the "signal invalid" raw value, if the sensor has one
    choices: dict[int, str] = field(default_factory=dict)  # the DBC's VAL_ table (raw -> name)

    @property
    def raw_min(self) -> int:
        return -(1 << (self.length - 1)) if self.is_signed else 0

    @property
    def raw_max(self) -> int:
        return (1 << (self.length - 1)) - 1 if self.is_signed else (1 << self.length) - 1


@dataclass(frozen=True)
class MessageSpec:
    """One frame's rules: what opendbc keeps in its const safety tables, read from the DBC."""

    name: str
    frame_id: int
    length: int
    cycle_s: float
    senders: tuple[str, ...]
    receivers: tuple[str, ...]
    signals: dict[str, SignalSpec]
    e2e: E2EConfig | None
    counter_signal: str | None
    crc_signal: str | None
    harness: bool
    secoc: SecOCConfig | None = None  # authenticated: its layout
    xcp: bool = False  # an XCP on CAN frame (calibration protocol: event-driven, no E2E)


def _attr(obj: object, name: str, default: object) -> object:
    """An attribute's value; ENUM values as their label (cantools gives the index)."""
    dbc = getattr(obj, "dbc", None)
    if dbc is None or name not in dbc.attributes:
        return default
    attr = dbc.attributes[name]
    if attr.definition.type_name == "ENUM" and isinstance(attr.value, int):
        return attr.definition.choices[attr.value]
    return attr.value


def _secoc_config(db: Database, msg: Message) -> SecOCConfig | None:
    """The message's SecOC layout (``SecOCAuthTxBits`` > 0), or None."""
    def attr(key: str) -> int:
        return int(_attr(msg, key, 0))  # type: ignore[call-overload]

    if attr("SecOCAuthTxBits") == 0:
        return None
    sync_name = str(_attr(msg, "SecOCSyncMessage", ""))
    try:
        sync = db.get_message_by_name(sync_name)
    except KeyError:
        raise ValueError(f"message {msg.name}: SecOCSyncMessage {sync_name!r}: expected a "
                         "message of the DBC") from None
    e2e_signals = {_attr(sync, "E2ECounterSignal", ""), _attr(sync, "E2ECrcSignal", "")}
    data = [s for s in sync.signals if s.name not in e2e_signals]
    if len(data) != 1:
        raise ValueError(f"message {sync_name}: expected one freshness signal besides E2E")
    crypto_name = str(_attr(msg, "SecOCCryptoMessage", "")) or None
    if crypto_name is not None:
        try:
            crypto = db.get_message_by_name(crypto_name)
        except KeyError:
            raise ValueError(f"message {msg.name}: SecOCCryptoMessage {crypto_name!r}: "
                             "expected a message of the DBC") from None
        bits = attr("SecOCMessageLinkBits") + attr("SecOCFreshnessTxBits") + \
            attr("SecOCAuthTxBits")
        if crypto.length * 8 != bits:
            raise ValueError(f"message {crypto_name}: expected {bits // 8} bytes (link, "
                             "freshness and MAC bits)")
    return SecOCConfig(data_id=attr("SecOCDataID"), payload_len=attr("SecOCPayloadLength"),
                       freshness_bits=attr("SecOCFreshnessBits"),
                       tx_bits=attr("SecOCFreshnessTxBits"), mac_bits=attr("SecOCAuthTxBits"),
                       sync_message=sync_name, sync_signal=data[0].name,
                       sync_bits=data[0].length, crypto_message=crypto_name,
                       link_bits=attr("SecOCMessageLinkBits"))


def _message_spec(db: Database, msg: Message) -> MessageSpec:
    assert db.dbc is not None  # a DBC file always has its specifics
    defaults = {name: d.default_value for name, d in db.dbc.attribute_definitions.items()}
    signals = {}
    receivers: set[str] = set()
    for sig in msg.signals:
        if sig.minimum is None or sig.maximum is None:
            raise ValueError(f"signal {msg.name}.{sig.name}: expected a [min|max] range")
        invalid = _attr(sig, "SigInvalidRaw", None)  # set on the signal, or no invalid value
        signals[sig.name] = SignalSpec(
            name=sig.name, scale=float(sig.scale), offset=float(sig.offset),
            minimum=float(sig.minimum), maximum=float(sig.maximum), unit=sig.unit or "",
            length=sig.length, is_signed=sig.is_signed,
            invalid_raw=None if invalid is None else int(invalid),  # type: ignore[call-overload]
            choices={int(k): str(v) for k, v in (sig.choices or {}).items()},
        )
        receivers.update(sig.receivers)
    profile = _attr(msg, "E2EProfile", "None")
    cycle_s = (msg.cycle_time or 0) / 1000.0
    e2e = None
    counter = crc = None
    if profile == "P01":
        counter = str(_attr(msg, "E2ECounterSignal", ""))
        crc = str(_attr(msg, "E2ECrcSignal", ""))
        e2e = E2EConfig(
            data_id=int(_attr(msg, "E2EDataID", 0)),  # type: ignore[call-overload]
            length=msg.length, cycle_s=cycle_s,
            timeout_cycles=int(_attr(msg, "E2ETimeoutCycles",  # type: ignore[call-overload]
                                     defaults["E2ETimeoutCycles"])),
            max_delta_counter=int(_attr(msg, "E2EMaxDeltaCounter",  # type: ignore[call-overload]
                                        defaults["E2EMaxDeltaCounter"])),
            covered=int(_attr(msg, "E2EDataLength", 0)),  # type: ignore[call-overload]
        )
    return MessageSpec(
        name=msg.name, frame_id=msg.frame_id, length=msg.length, cycle_s=cycle_s,
        senders=tuple(msg.senders), receivers=tuple(sorted(receivers)), signals=signals,
        e2e=e2e, counter_signal=counter, crc_signal=crc,
        harness=_attr(msg, "HarnessFrame", "No") == "Yes", secoc=_secoc_config(db, msg),
        xcp=_attr(msg, "XcpFrame", "No") == "Yes",
    )


class Network:
    """The loaded DBC: cantools database plus the rule tables."""

    def __init__(self, path: Path | str = DBC_PATH) -> None:
        self.path = Path(path)
        db = cantools.database.load_file(str(self.path), strict=True)
        if not isinstance(db, Database):
            raise TypeError(f"{self.path}: expected a CAN database")
        self.db: Database = db
        self.messages: dict[str, MessageSpec] = {m.name: _message_spec(self.db, m)
                                                 for m in self.db.messages}
        self.by_id: dict[int, MessageSpec] = {s.frame_id: s for s in self.messages.values()}
        self.cantools_by_id: dict[int, Message] = {m.frame_id: m for m in self.db.messages}
        #: what the codec packs and unpacks payloads with (cantools' layout, precompiled)
        self.packers: dict[int, Packer] = {m.frame_id: packer_for(m) for m in self.db.messages}
        baudrate = self.db.dbc.attributes.get("Baudrate") if self.db.dbc is not None else None
        #: the bus's bit rate (the DBC's ``Baudrate`` attribute)
        self.bitrate_bit_s = int(baudrate.value) if baudrate is not None else 500_000

    def spec(self, name: str) -> MessageSpec:
        try:
            return self.messages[name]
        except KeyError:
            raise KeyError(f"message {name!r}: not in {self.path.name}") from None

    def received_by(self, node: str) -> list[MessageSpec]:
        return [s for s in self.messages.values() if node in s.receivers]


@cache
def load_network() -> Network:
    """The shipped network, loaded once per process."""
    return Network()
