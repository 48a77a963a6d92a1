"""The runners: :func:`run` takes a :class:`~hil.spec.RunSpec` and gives a :class:`RunResult`.

* ``mil``: plant and ECU core in one process, no bus (:mod:`hil.rig.mil`).
* the rig, :func:`run_rig`: plant and ECU nodes on a real python-can bus, supervised, logged.

* ``virtual``: both nodes as threads of this process on one virtual channel (python-can's
  virtual bus does not cross processes).
* no interface given: a loopback broker (``hil.rig.broker.Broker``: our frame relay,
  ``interface="relay"``) is started and both nodes run as separate processes
  (``python -m plant``, ``python -m ecu``) over it.
* any other python-can interface (``socketcan``/``vcan0``, a real adapter): separate processes
  on that bus, no broker.

When logs are asked for, a listener on the same bus counts every frame and writes them through
python-can's writers (the extension picks the format: ``.blf``, ``.asc``, ``.log``, ``.csv``,
``.mf4`` ...), harness frames included; without logs the frame counts are the nodes' own.
If a child dies the others are stopped, the plant still writes what it recorded, and
:class:`RigError` says which child and how; nothing is left running (also on Ctrl-C).
"""

from __future__ import annotations

import uuid
from collections.abc import Callable

from dbc.network import load_network
from hil.rig.faults import parse_fault
from hil.rig.inprocess import run_virtual
from hil.rig.listen import close_bus
from hil.rig.mil import run_mil
from hil.rig.processes import run_processes
from hil.rig.result import RigError, RunResult
from hil.spec import RunSpec

__all__ = ["RigError", "RunResult", "close_bus", "run", "run_rig"]


def run(spec: RunSpec, *, on_started: Callable[[dict[str, int]], None] | None = None,
        progress: Callable[[float, float], None] | None = None) -> RunResult:
    """Run ``spec`` in its mode: in process (``mil``) or on the rig (lock-step, real time).
    ``on_started`` gets the child processes' pids; ``progress(sim_s, duration_s)`` is
    called as the run advances."""
    if spec.mode == "mil":
        return run_mil(spec, progress)
    return run_rig(spec, on_started=on_started, progress=progress)


def run_rig(spec: RunSpec, *, on_started: Callable[[dict[str, int]], None] | None = None,
            progress: Callable[[float, float], None] | None = None) -> RunResult:
    """Run ``spec`` (lock-step or real time) on the rig. ``on_started`` gets the child
    processes' pids; ``progress(sim_s, duration_s)`` is called as the run advances."""
    cal, scenario, bus = spec.calibration, spec.scenario, spec.bus
    if cal is None:
        raise RigError("the rig needs the ECU: use --mil for --no-control runs")
    if spec.mode not in ("lockstep", "realtime"):
        raise RigError(f"mode {spec.mode!r}: expected lockstep or realtime")
    if spec.model_options.get("input_delay_s"):
        raise RigError("--param input_delay_s: expected --mil (the rig's delay is its own: "
                       "the bus and the nodes' scheduling)")
    net = load_network()
    faults = [parse_fault(f) for f in spec.faults]
    if faults and not (bus.interface == "virtual" and spec.mode == "lockstep"):
        raise RigError("--fault: expected --lockstep -i virtual (the injector sits in the "
                       "single-threaded rig)")
    if bus.interface == "virtual":
        # no trailing digits: BLF writers turn them into a 16-bit channel number
        on_sim = None if progress is None else (
            lambda sim_s: progress(sim_s, scenario.duration_s))
        res = run_virtual(scenario, cal, spec.mode,
                          bus.channel or f"hil-{uuid.uuid4().hex[:8]}-bus", net, spec.logs,
                          spec.model_options, faults, on_sim)
        early = res.early_end()
        if early:
            raise RigError(early, res)
        return res
    return run_processes(spec, cal, net, on_started, progress)
