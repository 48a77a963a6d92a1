"""Keep every CPU awake during a real-time run: one busy loop per CPU at ``SCHED_IDLE``.

Why: on a virtual machine an idle CPU halts, and waking a halted virtual CPU is up to the
host, which may first finish another guest's time slice. Measured on our 2-CPU VMs (commands
in bench/bench_rig.py and the issue notes): a SCHED_FIFO task alone, sleeping to 1-ms
deadlines, saw 20 stalls above 5 ms in 60 s (the worst 9.3 ms), none with a loop per CPU; in
60 s rig runs the ECU missed 0.4 periods a minute with the loops (8 runs) against 1.3 without
(3 runs), and its p99 lateness fell from 0.21-0.33 to 0.11-0.12 ms. It does not make zero
certain: the host can still stop the VM. This is the user-space form of the kernel's
``idle=poll``, which real-time tuning guides recommend against idle-exit latency.

``SCHED_IDLE``: every other task preempts the loops at once (the nodes, the broker, the rest
of the machine); each loop is pinned to its CPU and stops when its parent exits. The cost is
that the CPUs look 100 % busy while the run lasts.

    python -m canlink.keepawake --cpu N --parent PID    (started by :class:`KeepAwake`)
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence

from canlink.realtime import die_with_parent

__all__ = ["KeepAwake", "main"]

_CHECK_PARENT_S = 0.05


class KeepAwake:
    """A context manager: one ``SCHED_IDLE`` loop per CPU this process may use."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen[bytes]] = []

    def __enter__(self) -> KeepAwake:
        """Start the loops and return once each is at ``SCHED_IDLE`` and dies with this
        process (or has given up): while a loop starts it runs at normal priority, in the
        way of the nodes starting next, and a SIGKILL of this process would not end it."""
        cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        try:
            for cpu in cpus:
                self.procs.append(subprocess.Popen(
                    [sys.executable, "-m", "canlink.keepawake", "--cpu", str(cpu),
                     "--parent", str(os.getpid())], stdin=subprocess.DEVNULL,
                    stdout=subprocess.PIPE))
            for p in self.procs:
                assert p.stdout is not None
                p.stdout.readline()  # "spinning", or nothing if it gave up
                p.stdout.close()
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        for p in self.procs:
            p.terminate()
        for p in self.procs:
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def spin(cpu: int, parent: int, ready: Callable[[], None] = lambda: None) -> None:
    """Busy-loop on ``cpu`` at the lowest priority until ``parent`` is gone (the kernel
    kills the loop when it dies; the loop also checks, for a parent gone before that);
    ``ready()`` once it is in place."""
    die_with_parent(signal.SIGKILL)  # nothing to write: no handler, no Python needed
    try:
        os.sched_setaffinity(0, {cpu})
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        return  # cannot stay out of the way: do not spin at all
    ready()
    while os.getppid() == parent:
        end = time.monotonic() + _CHECK_PARENT_S
        while time.monotonic() < end:
            pass


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m canlink.keepawake")
    ap.add_argument("--cpu", type=int, required=True)
    ap.add_argument("--parent", type=int, required=True)
    args = ap.parse_args(argv)
    try:
        spin(args.cpu, args.parent, ready=lambda: print("spinning", flush=True))
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
