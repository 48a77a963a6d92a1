"""A real-time section asks for SCHED_FIFO where the process may (root or CAP_SYS_NICE), says
whether it got it, and gives the former policy back when it ends. A process armed with
``die_with_parent`` gets its signal when the process that started it dies, SIGKILL
included."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from canlink.realtime import fifo_priority

# a child that says when it is armed and when the signal its parent's death sends arrives
_CHILD = ("import os, signal\n"
          "from canlink.realtime import die_with_parent\n"
          "signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGUSR1})\n"
          "print('armed', die_with_parent(signal.SIGUSR1), os.getppid(), flush=True)\n"
          "got = signal.sigtimedwait({signal.SIGUSR1}, 20.0)\n"  # a bound, not a wait for it
          "print('parent gone' if got else 'no signal', flush=True)\n")
# the parent: starts the child with its pid in the child's environment, then waits
_PARENT = ("import subprocess, sys\nfrom canlink.realtime import child_env\n"
           f"subprocess.Popen([sys.executable, '-c', {_CHILD!r}], env=child_env())\n"
           "sys.stdin.read()\n")


def test_fifo_priority_says_what_it_got_and_restores_the_policy():
    before = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    with fifo_priority(3) as got:
        inside = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    assert inside == ((os.SCHED_FIFO, 3) if got else before)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux's")
def test_a_process_armed_to_die_with_its_parent_is_signalled_when_the_parent_is_killed():
    parent = subprocess.Popen([sys.executable, "-c", _PARENT], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        said, started_by, ppid = parent.stdout.readline().split()
        assert said == "armed" and int(started_by) == int(ppid) == parent.pid
        parent.kill()  # no handler, no clean-up: only the kernel can tell the child
        parent.wait()
        assert parent.stdout.readline() == "parent gone\n"  # the child's, on the shared pipe
    finally:
        parent.kill()
        parent.wait()
