"""The keep-awake loops: one per CPU, at SCHED_IDLE (everything else preempts them), pinned,
and gone when the run ends or their parent dies."""

import os
import subprocess
import sys

import pytest

from canlink.keepawake import KeepAwake

pytestmark = [pytest.mark.skipif(not hasattr(os, "SCHED_IDLE"), reason="Linux scheduling"),
              pytest.mark.realtime]


def _wait_for_policy(pid: int) -> int:
    """The loop sets its policy first thing; poll the kernel's view (no sleeping)."""
    for _ in range(10**7):
        policy = os.sched_getscheduler(pid)
        if policy == os.SCHED_IDLE:
            return policy
    return os.sched_getscheduler(pid)


def test_one_lowest_priority_loop_per_cpu_that_stops_with_the_run():
    cpus = os.sched_getaffinity(0)
    with KeepAwake() as awake:
        assert len(awake.procs) == len(cpus)
        for proc in awake.procs:
            assert _wait_for_policy(proc.pid) == os.SCHED_IDLE
        assert {next(iter(os.sched_getaffinity(p.pid))) for p in awake.procs} == cpus
    assert all(p.returncode is not None for p in awake.procs)


def test_a_loop_stops_by_itself_when_its_parent_dies():
    # a parent that starts the loops and is killed: its loops must not spin on as orphans
    parent = subprocess.Popen(
        [sys.executable, "-c", "from canlink.keepawake import KeepAwake\n"
         "import sys\nk = KeepAwake().__enter__()\n"
         "print(' '.join(str(p.pid) for p in k.procs), flush=True)\nsys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    pids = [int(x) for x in parent.stdout.readline().split()]
    parent.kill()
    parent.wait()
    for pid in pids:
        for _ in range(10**7):  # each loop checks its parent every 50 ms
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            with open(f"/proc/{pid}/stat") as fh:
                if fh.read().split()[2] == "Z":  # exited; reaped by init later
                    break
        else:
            pytest.fail(f"keep-awake loop {pid} outlived its parent")
