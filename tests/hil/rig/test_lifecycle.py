"""A stopped run leaves nothing behind: after SIGINT, SIGTERM, SIGHUP or SIGKILL to `hil run`,
no process of the run is left within 2 s and nothing of it is on disk (the key, the
calibration, the trace and the counters travel through pipes). Real processes, the real
CLI."""

import os
import signal
import subprocess
import sys
import time

import pytest
from children import default_sigint

pytestmark = [pytest.mark.slow, pytest.mark.realtime]


def _children(pid: int) -> set[int]:
    """Every descendant of ``pid`` (Linux /proc)."""
    found: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/task/{p}/children") as fh:
                kids = [int(x) for x in fh.read().split()]
        except OSError:
            continue
        found.update(kids)
        todo += kids
    return found


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rpartition(")")[2].split()[0] != "Z"  # a zombie is gone
    except OSError:
        return False


def _files_under(root) -> list[str]:
    return [os.path.join(d, f) for d, _, fs in os.walk(root) for f in fs]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP,
                                 signal.SIGKILL])
@pytest.mark.parametrize("mode", ["--realtime", "--lockstep"])
def test_a_signal_to_hil_run_stops_every_process_and_leaves_no_file(tmp_path, sig, mode):
    env = dict(os.environ, TMPDIR=str(tmp_path))
    hil = subprocess.Popen([sys.executable, "-m", "hil", "run", "tip-in", mode,
                            "--param", "duration_s=60"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                           env=env, start_new_session=True, preexec_fn=default_sigint)
    try:
        for line in hil.stderr:  # started (a node may still be starting its interpreter)
            if line.startswith("hil: started"):
                break
        kids = _children(hil.pid)
        assert len(kids) >= 3, kids  # broker, plant, ECU (and keep-awake loops)
        assert not [f for f in _files_under(tmp_path) if f.endswith(".key")]
        hil.send_signal(sig)
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and any(_alive(p) for p in kids | {hil.pid}):
            hil.poll()  # reap hil itself
        left = [p for p in kids | {hil.pid} if _alive(p)]
        assert left == [], f"still running after {sig.name}: {left}"
        assert hil.wait(1) != 0
        assert list(tmp_path.iterdir()) == []  # no key, trace, stats, not even a folder
    finally:
        for p in _children(hil.pid) | {hil.pid}:
            if _alive(p):
                os.kill(p, signal.SIGKILL)
        hil.wait()
