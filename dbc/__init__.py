"""The bus contract: ``powertrain.dbc``, its rule tables, E2E protection and the codec.

Imports nothing else of this project; the ECU and the plant both import it.
"""

from dbc.codec import CodecError, EncodeError, Receiver, RxResult, Transmitter, phys_to_raw
from dbc.e2e import E2EChecker, E2EConfig, E2EStatus, crc8_p01, protect
from dbc.network import DBC_PATH, MessageSpec, Network, SignalSpec, load_network

__all__ = ["DBC_PATH", "CodecError", "E2EChecker", "E2EConfig", "E2EStatus", "EncodeError",
           "MessageSpec", "Network", "Receiver", "RxResult", "SignalSpec", "Transmitter",
           "crc8_p01", "load_network", "phys_to_raw", "protect"]
