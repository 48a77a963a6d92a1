"""Studies on Dask: the same results, run for run, on one local worker, two, and a separate
scheduler with two worker processes (real ``dask scheduler`` / ``dask worker`` processes on
127.0.0.1, started and stopped here); a worker killed mid-study loses no run; a study that
streams its results resumes where it stopped, and a file other code wrote is refused."""

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from hil.errors import UsageError
from hil.studies import engine
from hil.studies.engine import ClusterSpec, code_fingerprint, run_key, run_study
from hil.studies.sweep import Case, run_case

pytestmark = pytest.mark.slow  # worker processes

CASES = [Case("tip-in", (f"gain={g}", "schedule=constant", "duration_s=1.5"), label=str(g))
         for g in (150, 250, 350, 450, 550)]
QUIET = {"progress": lambda *_: None}


@pytest.fixture(scope="module")
def scheduler():
    """A Dask scheduler and two single-threaded workers, as separate processes."""
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                              "--host", "127.0.0.1", "--port", "0",
                              "--dashboard-address", "127.0.0.1:0"],
                             stderr=subprocess.PIPE, text=True)
    address = None
    for line in sched.stderr:  # the scheduler says where it listens, then keeps logging
        if "Scheduler at:" in line:
            address = line.split("Scheduler at:")[1].strip()
            break
    assert address, "the scheduler never said where it listens"
    workers = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                 "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"],
                                stderr=subprocess.DEVNULL) for _ in range(2)]
    from distributed import Client

    with Client(address) as client:
        client.wait_for_workers(2, timeout=120)
    yield address
    for p in workers + [sched]:
        p.terminate()
    for p in workers + [sched]:
        p.wait(timeout=30)
    sched.stderr.close()


def kpis(results):
    return [{k: v for k, v in r.items()} for r in results]


def test_results_are_identical_on_one_worker_two_and_a_separate_scheduler(scheduler):
    one = run_study(run_case, CASES, ClusterSpec(workers=1), **QUIET)
    two = run_study(run_case, CASES, ClusterSpec(workers=2), **QUIET)
    remote = run_study(run_case, CASES, ClusterSpec(scheduler=scheduler), **QUIET)
    assert kpis(one) == kpis(two) == kpis(remote)
    assert [r["label"] for r in one] == [c.label for c in CASES]  # in the items' order
    assert len({r["overshoot_pct"] for r in one}) == len(CASES)  # the runs differ


def test_the_scheduler_address_can_come_from_dasks_configuration(scheduler, monkeypatch):
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", scheduler)
    import dask

    dask.config.refresh()
    try:
        seen = run_study(_pid_of_worker(), list(range(4)), ClusterSpec(), **QUIET)
    finally:
        monkeypatch.delenv("DASK_SCHEDULER_ADDRESS")
        dask.config.refresh()
    assert os.getpid() not in seen


def _pid_of_worker():
    """A function the workers get by value (a test module is not importable on them)."""
    def pid(_item):
        return os.getpid()
    return pid


def test_a_worker_killed_mid_study_loses_no_run(scheduler, tmp_path):
    """The first attempt at run 2 kills its worker process (SIGKILL, as the OOM killer
    would); the scheduler re-runs it elsewhere, and every run is there exactly once."""
    marker = str(tmp_path / "killed")

    def fragile(item):
        if item == 2 and not os.path.exists(marker):
            open(marker, "w").close()
            os.kill(os.getpid(), signal.SIGKILL)
        return {"item": item, "pid": os.getpid()}

    results = tmp_path / "results.jsonl"
    out = run_study(fragile, list(range(6)), ClusterSpec(scheduler=scheduler), results,
                    **QUIET)
    assert os.path.exists(marker)  # a worker really died
    assert [r["item"] for r in out] == list(range(6))
    rows = [json.loads(line) for line in results.read_text().splitlines()]
    assert sorted(r["result"]["item"] for r in rows) == list(range(6))  # once each


def test_a_study_resumes_from_its_results_file(tmp_path):
    results = tmp_path / "results.jsonl"
    first = run_study(run_case, CASES[:3], ClusterSpec(workers=2), results, **QUIET)
    with results.open("a") as f:
        f.write('{"key": "torn')  # a study killed while writing its last line

    def must_not_run(case):
        if case in CASES[:3]:
            raise AssertionError(f"{case.label} ran again")
        return run_case(case)

    again = run_study(must_not_run, CASES, ClusterSpec(workers=2), results, **QUIET)
    assert again[:3] == first
    lines = results.read_text().splitlines()
    assert lines[3] == '{"key": "torn'
    keys = [json.loads(line)["key"] for k, line in enumerate(lines) if k != 3]
    assert sorted(keys) == sorted(run_key(c) for c in CASES)  # each run once


def test_a_results_file_from_other_code_is_refused_and_kept(tmp_path):
    """An item does not say which controller ran it: a file written by other code (here its
    fingerprint changed, as an edited ECU's would) is refused, not mixed in."""
    results = tmp_path / "results.jsonl"
    run_study(run_case, CASES[:2], ClusterSpec(workers=1), results, **QUIET)
    rows = [json.loads(line) for line in results.read_text().splitlines()]
    assert {r["code"] for r in rows} == {code_fingerprint()}
    other = "".join(json.dumps({**r, "code": "0123456789abcdef"}) + "\n" for r in rows)
    results.write_text(other)
    with pytest.raises(UsageError, match=r"results\.jsonl: holds results of other code"):
        run_study(run_case, CASES, ClusterSpec(workers=1), results, **QUIET)
    assert results.read_text() == other


def test_the_fingerprint_follows_the_source_and_nothing_else(tmp_path):
    installed = Path(engine.__file__).resolve().parents[2]
    for package in ("canlink", "dbc", "ecu", "hil", "plant"):
        shutil.copytree(installed / package, tmp_path / package)
    assert code_fingerprint(tmp_path) == code_fingerprint()
    cache = tmp_path / "ecu" / "__pycache__"
    cache.mkdir(exist_ok=True)
    (cache / "core.cpython-311.pyc").write_bytes(b"stale")
    (tmp_path / "hil" / "notes.txt").write_text("not source")
    assert code_fingerprint.__wrapped__(tmp_path) == code_fingerprint()
    core = tmp_path / "ecu" / "c" / "ecu_core.c"
    core.write_text(core.read_text() + "\n/* edited */\n")
    assert code_fingerprint.__wrapped__(tmp_path) != code_fingerprint()


def test_progress_reports_every_run(tmp_path):
    seen = []
    run_study(_pid_of_worker(), list(range(5)), ClusterSpec(workers=2),
              progress=lambda done, fresh: seen.append(done))
    assert seen == [1, 2, 3, 4, 5]


def test_the_dashboard_is_served_on_loopback_only_when_asked(capsys):
    from hil.studies.engine import dask_client

    with dask_client(ClusterSpec(workers=1, dashboard=True)) as client:
        link = client.dashboard_link
    assert link.startswith("http://127.0.0.1:")
    assert f"Dask dashboard: {link}" in capsys.readouterr().err


def test_an_unreachable_scheduler_is_one_clear_error():
    import socket

    import dask

    from hil.errors import HilError

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}), \
            pytest.raises(HilError, match=f"--scheduler tcp://127.0.0.1:{port}: cannot connect"):
        run_study(_pid_of_worker(), [1], ClusterSpec(scheduler=f"tcp://127.0.0.1:{port}"),
                  **QUIET)
