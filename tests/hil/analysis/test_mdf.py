"""``run.mf4``: a lock-step run's ``--out`` folder as a user gets it, opened with asammdf (not
our reader). The raw bus log is the same frames as ``run.blf``; every DBC message is a
channel group of physical signals with the DBC's units on simulation time, equal to
``decoded.csv`` and to asammdf's own decoding of the raw log with the DBC. Without asammdf a
``.mf4`` log is refused with the package's name and nothing is written."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from dbc.network import load_network
from plant.runner import PREROLL_PERIODS

asammdf = pytest.importorskip("asammdf", reason="the mdf extra (in the test extra) is missing")

NET = load_network()
WITHOUT_ASAMMDF = ("import sys; sys.modules['asammdf'] = None; "  # as if it were not installed
                   "from hil.cli import main; sys.exit(main(sys.argv[1:]))")


def _hil(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hil", *args], capture_output=True,
                          text=True, timeout=300)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("mdf") / "s1"
    done = _hil("run", "tip-in", "--lockstep", "--param", "duration_s=1.5", "--out", str(out))
    assert done.returncode == 0, done.stderr
    return out


@pytest.fixture(scope="module")
def mdf(run_dir):
    with asammdf.MDF(str(run_dir / "run.mf4")) as m:
        yield m


def _csv_rows(run_dir) -> dict[str, list[dict[str, str]]]:
    rows: dict[str, list[dict[str, str]]] = {}
    with open(run_dir / "decoded.csv", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            rows.setdefault(row["message"], []).append(row)
    return rows


def _group(mdf, message: str) -> int:
    found = [i for i, g in enumerate(mdf.groups) if g.channel_group.acq_name == message]
    assert len(found) == 1, message
    return found[0]


def test_every_message_on_the_bus_is_a_group_of_its_signals_with_the_dbc_units(mdf, run_dir):
    sent = set(_csv_rows(run_dir))
    assert {"EMS_1", "CLUTCH_REQ", "CLUTCH_STATUS", "CLUTCH_DIAG", "HARNESS_SYNC"} <= sent
    for message in sent:
        group = _group(mdf, message)
        for sig in NET.db.get_message_by_name(message).signals:
            got = mdf.get(sig.name, group=group)
            assert got.unit == (sig.unit or ""), sig.name
    assert mdf.get("ClampForceReq").unit == "N"


def test_the_decoded_signals_are_decoded_csv_on_simulation_time(mdf, run_dir):
    rows = _csv_rows(run_dir)
    for message, signal in [("EMS_1", "EngineSpeed"), ("CLUTCH_REQ", "ClampForceReq"),
                            ("CLUTCH_DIAG", "AccelMeasured"), ("CLUTCH_STATUS", "EcuMode")]:
        got = mdf.get(signal, group=_group(mdf, message), raw=True)
        want = rows[message]
        assert len(got) == len(want) > 100, signal
        assert np.allclose(got.timestamps, [float(r["sim_time_s"]) for r in want])
        assert np.allclose(got.samples.astype(float), [float(r[signal]) for r in want])
    # an enumeration keeps the DBC's value table
    assert b"TipIn" in set(mdf.get("EcuMode").samples.tolist())


def test_simulation_time_is_zero_at_the_scenario_start_and_negative_in_the_pre_roll(mdf):
    sync = mdf.get("SimTime", group=_group(mdf, "HARNESS_SYNC"))
    step = mdf.get("SyncStep", group=_group(mdf, "HARNESS_SYNC")).samples
    stepping = step < 2**24 - 2  # not the probe or end-of-run syncs
    t, sim = sync.timestamps[stepping], sync.samples[stepping]
    assert np.all(np.diff(t) > 0)
    running = sim > 0
    assert np.allclose(t[running], sim[running])  # in lock-step a sync is at its own time
    assert np.sum(t < 0) == PREROLL_PERIODS  # the pre-roll's syncs, one per period, before 0
    assert np.allclose(np.diff(t), 0.01)  # the bus's clock: one ECU period per sync


def test_asammdf_decodes_the_raw_log_with_the_dbc_to_the_same_values(mdf):
    extracted = mdf.extract_bus_logging({"CAN": [(str(NET.path), 0)]})
    for signal in ("EngineSpeed", "ClampForceReq", "AccelMeasured", "ClutchTorqueCmd"):
        ours = mdf.get(signal).samples
        theirs = extracted.get(signal).samples
        assert len(ours) == len(theirs) and np.allclose(ours, theirs), signal


def test_hil_decode_reads_run_mf4_as_it_reads_run_blf(run_dir):
    stats = [json.loads(_hil("decode", str(run_dir / f"run.{ext}"), "--json").stdout)
             for ext in ("mf4", "blf")]
    assert stats[0]["messages"] == stats[1]["messages"]
    assert stats[0]["bus_load_pct"] == pytest.approx(stats[1]["bus_load_pct"], rel=1e-6)


def test_hil_plot_draws_run_mf4(run_dir, tmp_path):
    done = _hil("plot", str(run_dir / "run.mf4"), "--out", str(tmp_path / "p.png"))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "p.png").stat().st_size > 10_000


def test_an_mf4_log_without_asammdf_names_the_file_and_the_package(tmp_path):
    log = tmp_path / "x.mf4"
    done = subprocess.run([sys.executable, "-c", WITHOUT_ASAMMDF, "run", "tip-in",
                           "--lockstep", "--log", str(log)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and str(log) in done.stderr
    assert "asammdf" in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_out_without_asammdf_writes_everything_else_and_says_so(tmp_path):
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-c", WITHOUT_ASAMMDF, "run", "tip-in",
                           "--lockstep", "--param", "duration_s=1", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "run.mf4 not written" in done.stderr and "asammdf" in done.stderr
    assert {"run.blf", "decoded.csv", "kpis.json", "plot.png"} <= {p.name for p in
                                                                    out.iterdir()}
    assert not (out / "run.mf4").exists()
