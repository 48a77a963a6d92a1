"""A real-time section asks for SCHED_FIFO where the process may (root or CAP_SYS_NICE), says
whether it got it, and gives the former policy back when it ends."""

from __future__ import annotations

import os

from canlink.realtime import fifo_priority


def test_fifo_priority_says_what_it_got_and_restores_the_policy():
    before = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    with fifo_priority(3) as got:
        inside = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    assert inside == ((os.SCHED_FIFO, 3) if got else before)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
