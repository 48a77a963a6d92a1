"""The names and numbers of the bus contract that code compares against, read from the DBC's
value tables once: the harness sync's sentinels (``VAL_ SyncStep``), the ECU's modes
(``VAL_ EcuMode``), the bit rate. Nodes and harness import them from here instead of writing
``0xFFFFFFFF`` or ``"TipInBacklash"`` themselves (the ECU core keeps its mode numbers as
integer constants, embedded style; a test ties them to this table)."""

from __future__ import annotations

from dbc.network import load_network

__all__ = ["BITRATE_BIT_S", "MODE_NAMES", "SYNC_END_OF_RUN", "SYNC_PROBE", "value_of"]


def value_of(message: str, signal: str, name: str) -> int:
    """The raw value the DBC's ``VAL_`` table gives ``name`` for ``message.signal``."""
    choices = load_network().spec(message).signals[signal].choices
    for raw, label in choices.items():
        if label == name:
            return raw
    raise KeyError(f"{message}.{signal}: no value named {name!r} (expected one of "
                   f"{', '.join(choices.values())})")


#: HARNESS_SYNC.SyncStep: the run is over
SYNC_END_OF_RUN = value_of("HARNESS_SYNC", "SyncStep", "EndOfRun")
#: HARNESS_SYNC.SyncStep: is an ECU there? (answered, no step)
SYNC_PROBE = value_of("HARNESS_SYNC", "SyncStep", "Probe")
#: CLUTCH_STATUS.EcuMode: raw value -> name
MODE_NAMES: dict[int, str] = dict(load_network().spec("CLUTCH_STATUS").signals["EcuMode"].choices)
#: bits per second on the bus
BITRATE_BIT_S = load_network().bitrate_bit_s
