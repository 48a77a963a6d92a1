"""Logs of a lock-step run are on the bus's clock: every third-party reader sees the DBC's
cycle times and a real bus load; every message goes out at its DBC cycle in every mode; the
decoder flags a message sent faster than its cycle."""

import can
import pytest

from dbc.busload import bus_load
from dbc.network import load_network
from ecu.calibration import calibrate
from hil.analysis.decode import decode_log
from hil.rig import run_rig
from hil.spec import BusSpec, RunSpec
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

NET = load_network()
CAL = calibrate(vehicle_data(default_params()), 0.010)


@pytest.mark.parametrize("interface", ["virtual", None])  # None: broker, processes
def test_a_lockstep_log_keeps_every_dbc_cycle_and_a_real_bus_load(tmp_path, interface):
    log = tmp_path / "run.blf"
    scen = load_scenario("tip-in").with_overrides(duration_s=2.0)
    res = run_rig(RunSpec(scen, CAL, "lockstep", bus=BusSpec(interface), logs=(str(log),)))
    dec = decode_log(log)
    stamps = [m.timestamp for m in can.LogReader(str(log))]
    span = stamps[-1] - stamps[0]
    assert span == pytest.approx(2.0 + 64 * 0.010, abs=0.02)  # pre-roll + run, not wall time
    assert res.wall_s < span or interface is None  # recorded faster than it plays
    for name in ("EMS_1", "ESC_WHEEL", "TCU_1", "ESC_2", "CLUTCH_REQ", "CLUTCH_STATUS",
                 "CLUTCH_DIAG", "CLUTCH_E2E_DIAG"):
        st = dec.stats[name]
        assert st.cycle_ms == pytest.approx(NET.spec(name).cycle_s * 1e3, rel=0.01), name
        assert st.violations == 0 and st.early == 0 and st.e2e_errors == 0, name
    assert dec.stats["ESC_2"].count * 2 == pytest.approx(dec.stats["EMS_1"].count, abs=2)
    # every designed frame at its cycle, worst-case stuffed: the DBC's load (`hil busload`)
    assert dec.bus_load_pct == pytest.approx(100 * bus_load(NET).total, rel=0.03)


def test_a_message_sent_faster_than_its_cycle_is_flagged_early(tmp_path):
    from dbc.codec import Transmitter

    tx = Transmitter(NET)
    log = tmp_path / "fast.asc"
    with can.Logger(str(log)) as writer:
        for k in range(50):  # EMS_1 every 4 ms instead of 10
            msg = tx.message("EMS_1", {"EngineSpeed": 1500.0, "EngineTorqueActual": 10.0,
                                       "AccelPedalPos": 10.0})
            msg.timestamp = 1000.0 + 0.004 * k
            writer.on_message_received(msg)
    st = decode_log(log).stats["EMS_1"]
    assert st.early == 49 and st.violations == 0
