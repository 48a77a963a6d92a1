"""The contract's names and numbers are the DBC's: the ECU core's mode constants, the sync
sentinels and the bit rate come from one place and agree with the value tables."""

import cantools

from dbc import contract
from dbc.network import DBC_PATH, load_network
from ecu import modes
from ecu.io import ECU_RX, ECU_TX


def test_the_ecu_cores_mode_numbers_are_the_dbcs_value_table():
    core = {modes.INIT: "Init", modes.IDLE: "Idle", modes.TIP_IN: "TipIn",
            modes.TIP_IN_BACKLASH: "TipInBacklash", modes.TIP_OUT: "TipOut",
            modes.REENGAGE: "ReEngage", modes.FAULT: "Fault"}
    assert core == contract.MODE_NAMES


def test_sync_sentinels_and_bitrate_are_read_from_the_dbc():
    db = cantools.database.load_file(str(DBC_PATH))
    choices = {str(v): k for k, v in db.get_message_by_name("HARNESS_SYNC")
               .get_signal_by_name("SyncStep").choices.items()}
    width = db.get_message_by_name("HARNESS_SYNC").get_signal_by_name("SyncStep").length
    assert contract.SYNC_END_OF_RUN == choices["EndOfRun"] == (1 << width) - 1  # all ones
    assert contract.SYNC_PROBE == choices["Probe"]
    assert contract.BITRATE_BIT_S == int(db.dbc.attributes["Baudrate"].value)


def test_what_the_ecu_reads_and_sends_is_what_the_dbc_routes_to_and_from_it():
    net = load_network()
    secoc = {n for s in net.messages.values() if s.secoc
             for n in (s.secoc.crypto_message, s.secoc.sync_message) if n}  # the codec's
    received = {s.name for s in net.received_by("CLUTCH_ECU")
                if not s.harness and not s.xcp and s.name not in secoc}  # XCP: ecu.xcp's
    assert set(ECU_RX) == received
    sent = {s.name for s in net.messages.values()
            if "CLUTCH_ECU" in s.senders and not s.harness and s.name != "CLUTCH_FRESHNESS"}
    assert set(ECU_TX) <= sent
