"""The keep-awake loops: one per CPU, at SCHED_IDLE (everything else preempts them) and
pinned by the time KeepAwake is entered, and gone when the run ends or their parent dies."""

import os
import subprocess
import sys

import pytest

from canlink.keepawake import KeepAwake

pytestmark = [pytest.mark.skipif(not hasattr(os, "SCHED_IDLE"), reason="Linux scheduling"),
              pytest.mark.realtime]


def test_one_lowest_priority_loop_per_cpu_in_place_on_entry_that_stops_with_the_run():
    cpus = os.sched_getaffinity(0)
    with KeepAwake() as awake:
        assert len(awake.procs) == len(cpus)
        # no loop still starting at normal priority, in the way of what starts next
        assert [os.sched_getscheduler(p.pid) for p in awake.procs] == \
            [os.SCHED_IDLE] * len(cpus)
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
        for _ in range(10**7):  # the kernel kills a loop whose parent dies
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            with open(f"/proc/{pid}/stat") as fh:
                if fh.read().split()[2] == "Z":  # exited; reaped by init later
                    break
        else:
            pytest.fail(f"keep-awake loop {pid} outlived its parent")
