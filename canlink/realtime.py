"""Process plumbing for the bus nodes: real-time sections and a clean stop on SIGTERM (shared
here because ``dbc`` is the one package both nodes import; it has nothing to do with the DBC
itself)."""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

__all__ = ["PARENT_PID_ENV", "CpuMeter", "ParentWatch", "StopRequestedError", "child_env",
           "die_with_parent", "fifo_priority", "percentiles", "realtime_section", "run_node",
           "stop_on_sigterm"]


class StopRequestedError(Exception):
    """SIGTERM arrived: the node ends its run and still writes what it recorded."""


def _raise_stop(signum: int, frame: object) -> None:
    raise StopRequestedError


def stop_on_sigterm() -> None:
    """Turn SIGTERM (how the harness stops a child) and SIGHUP (its terminal went away) into
    :class:`StopRequestedError`."""
    signal.signal(signal.SIGTERM, _raise_stop)
    signal.signal(signal.SIGHUP, _raise_stop)


#: the starting process's pid, in a child's environment (:func:`child_env`)
PARENT_PID_ENV = "ANTISHUFFLE_PARENT_PID"


def child_env() -> dict[str, str]:
    """The environment for a child that watches this process (:class:`ParentWatch`)."""
    return {**os.environ, PARENT_PID_ENV: str(os.getpid())}


class ParentWatch:
    """Exit with the process that started this one, even if it was SIGKILLed: Linux sends us
    SIGTERM when it dies (:func:`die_with_parent`, also armed by :mod:`canlink.nodestart`
    before a node's imports). A parent that died before the call is caught by comparing the
    parent's pid with the one the parent put in our environment (:func:`child_env`).
    :attr:`orphaned` tells a node its results have no reader left (it then writes none:
    nothing left behind in a dead harness's folder)."""

    def __init__(self) -> None:
        self.parent = die_with_parent()
        if self.orphaned:
            raise StopRequestedError

    @property
    def orphaned(self) -> bool:
        return os.getppid() != self.parent


_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_parent(signum: int = signal.SIGTERM) -> int:
    """Ask Linux to send ``signum`` when the process that started this one dies; the pid of
    that process (from :func:`child_env`, else the current parent). Compare it with
    ``os.getppid()`` after the call: a parent that died before it sends nothing."""
    started_by = os.environ.get(PARENT_PID_ENV, "")
    try:
        _libc().prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the harness's own stop still works
        pass
    return int(started_by) if started_by.isdigit() else os.getppid()


def run_node(main: Callable[[Sequence[str] | None, ParentWatch], int],
             argv: Sequence[str] | None) -> int:
    """A node's process: SIGTERM or SIGHUP (also sent when the process that started it dies)
    stop it and it still writes its outputs, unless that process is gone (no one is left to
    read them); a stop before the run began exits 1 with nothing written."""
    stop_on_sigterm()
    try:
        return main(argv, ParentWatch())
    except StopRequestedError:
        return 1


@contextmanager
def fifo_priority(priority: int) -> Iterator[bool]:
    """SCHED_FIFO at ``priority`` where the process may ask for it (root or CAP_SYS_NICE;
    yields whether it got it), the former policy restored after. Only for a loop that sleeps
    between its work, or it starves the machine."""
    try:
        policy = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError):
        yield False
        return
    try:
        yield True
    finally:
        os.sched_setscheduler(0, policy[0], policy[1])


@contextmanager
def realtime_section(priority: int = 10) -> Iterator[bool]:
    """What a real-time loop needs from the OS and the interpreter: a real-time scheduling
    class (:func:`fifo_priority`; yields whether it got it) and no pause for a full garbage
    collection (collect and freeze what exists, then run without the cyclic collector: the
    loops make no cycles). Both loops sleep between deadlines, so the priority cannot starve
    the machine. Memory is locked (``mlockall``, where allowed), as real-time Linux guides
    ask, so no page fault of the node's own memory can stall a step (on our VMs the host's
    stalls dominate: no measurable change in missed periods, 7 runs with it against 3
    without)."""
    locked = _lock_memory()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        with fifo_priority(priority) as got:
            yield got
    finally:
        gc.enable()
        gc.unfreeze()
        if locked:
            _libc().munlockall()


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


def _lock_memory() -> bool:
    """Lock every current and future page of this process in RAM (Linux ``mlockall``)."""
    mcl_current, mcl_future = 1, 2  # <sys/mman.h> on Linux
    try:
        return bool(_libc().mlockall(mcl_current | mcl_future) == 0)
    except (OSError, AttributeError):
        return False


def percentiles(values: Sequence[float], scale: float = 1.0) -> dict[str, float | None]:
    """p50, p99 and max of a node's timing figures, times ``scale`` (None when empty)."""
    ordered = sorted(values)
    if not ordered:
        return {"p50": None, "p99": None, "max": None}
    n = len(ordered)
    return {"p50": ordered[n // 2] * scale, "p99": ordered[min(n - 1, int(0.99 * n))] * scale,
            "max": ordered[-1] * scale}


class CpuMeter:
    """CPU time and wall time of this process since it was made: a node's share of a core
    over its run (start-up excluded)."""

    def __init__(self) -> None:
        self._cpu0, self._wall0 = time.process_time(), time.monotonic()

    def as_dict(self) -> dict[str, float]:
        cpu, wall = time.process_time() - self._cpu0, time.monotonic() - self._wall0
        return {"cpu_s": cpu, "run_s": wall, "cpu_pct": 100.0 * cpu / wall if wall else 0.0}
