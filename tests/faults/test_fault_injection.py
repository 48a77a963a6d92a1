"""Faults on the bus path: the ECU never commands anything unsafe, falls back within its
timeout, recovers, and the log keeps the whole record (issue 7)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from ecu.calibration import calibrate
from hil.analysis.kpi import trace_kpis
from hil.errors import UsageError
from hil.rig import run_rig
from hil.rig.faults import parse_fault
from hil.spec import BusSpec, RunSpec
from hil.studies.fault_report import CATALOGUE, run_catalogue
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

CAL = calibrate(vehicle_data(default_params()), 0.010)
PREROLL = 64
#: input faults: FAULT mode within the 3-cycle E2E timeout plus one ECU period
REACTION_PERIODS = 4
#: 5 % loss on every message: S1's KPIs stay within these of the clean run
LOSS_OVERSHOOT_POINTS = 10.0  # measured: 17.2 % against 9.8 % clean (seeded loss)
LOSS_SLIP_AREA_REL = 0.25


def rig(*faults):
    return run_rig(RunSpec(load_scenario("tip-in"), CAL, "lockstep", bus=BusSpec("virtual"),
                           faults=tuple(faults)))


@pytest.fixture(scope="module")
def catalogue(tmp_path_factory):
    return run_catalogue(tmp_path_factory.mktemp("faults"))


def test_no_fault_makes_the_ecu_command_anything_unsafe(catalogue):
    assert len(catalogue) == len(CATALOGUE)
    for row in catalogue:
        assert row["unsafe_commands"] == 0, row["fault"]


def test_every_fault_run_recovers_and_its_log_is_complete(catalogue):
    for row in catalogue:
        assert row["recovered"], row["fault"]
        assert row["log_complete"], row["fault"]


def test_lost_inputs_during_the_transient_fall_back_within_the_timeout():
    res = rig("EMS_1:drop@0.55-0.75")
    modes = res.ecu["modes"][PREROLL:]
    start = 55  # ECU period of 0.55 s
    assert 6 in modes[start:start + REACTION_PERIODS + 1]
    assert 6 not in modes[:start]
    cmd = np.asarray(res.trace["clamp_cmd_n"])[::10]
    fault_at = start + modes[start:].index(6)
    assert all(b >= a for a, b in zip(cmd[fault_at:fault_at + 20], cmd[fault_at + 1:fault_at + 21],
                                      strict=True))  # ramps back, never lower
    assert modes[-1] == 1 and cmd[-1] == 4000.0


def test_loss_of_the_request_puts_the_actuator_to_its_safe_default():
    res = rig("CLUTCH_REQ:drop@0.7-0.8")
    t, cmd = res.trace["t_s"], res.trace["clamp_cmd_n"]
    window = (t >= 0.7 + 0.04) & (t < 0.8)  # 3-cycle timeout + one period
    assert np.all(cmd[window] == 4000.0)
    assert res.plant["safe_default_periods"] >= 5


def test_five_percent_loss_keeps_s1_within_a_band_of_the_clean_run(catalogue):
    clean = trace_kpis(rig().trace)
    lossy_res = rig(*[f"{m}:drop~5" for m in ("EMS_1", "ESC_WHEEL", "TCU_1", "ESC_2",
                                               "CLUTCH_REQ", "CLUTCH_STATUS", "CLUTCH_DIAG")])
    lossy = trace_kpis(lossy_res.trace)
    assert abs(lossy["overshoot_pct"] - clean["overshoot_pct"]) <= LOSS_OVERSHOOT_POINTS
    assert lossy["slip_area_rad"] == pytest.approx(clean["slip_area_rad"],
                                                   rel=LOSS_SLIP_AREA_REL)
    assert lossy["relock_s"] is not None
    assert lossy_res.plant["injected"]["dropped"] > 100
    row = next(r for r in catalogue if r["fault"] == "loss-5pct-all")
    assert row["frames_lost"] > 100


@pytest.mark.parametrize(("spec", "needle"), [
    ("EMS_1", "expected MESSAGE:KIND"),
    ("EMS_1:explode", "kind 'explode'"),
    ("NOPE:drop", "message 'NOPE'"),
    ("EMS_1:stick@1-2", "stick needs"),
    ("EMS_1:stick:Nope=1", "no signal 'Nope'"),
])
def test_bad_fault_specs_are_one_clear_error(spec, needle):
    with pytest.raises(UsageError, match=needle):
        parse_fault(spec)


@pytest.mark.slow
def test_fault_from_the_command_line():
    r = subprocess.run([sys.executable, "-m", "hil", "run", "tip-in", "--lockstep", "-i",
                        "virtual", "--fault", "EMS_1:drop@0.55-0.75", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["bus"]["plant"]["injected"]["dropped"] == 20
