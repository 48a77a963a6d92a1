"""Both nodes as processes (``python -m plant``, ``python -m ecu``) on a broker the rig starts
or on any python-can bus, supervised: a child that dies stops the run and says how."""

from __future__ import annotations

import contextlib
import io
import json
import os
import secrets
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import can
import numpy as np

from canlink.bus import BusOpenError, open_bus
from canlink.keepawake import KeepAwake
from dbc.network import Network
from ecu.calibration import Calibration
from hil.errors import HilError
from hil.rig.broker import Broker
from hil.rig.inprocess import WAIT_ECU_S
from hil.rig.listen import FrameCounter, close_bus, listen, quietly
from hil.rig.pipes import Sink, latest_progress, pipe_with, progress_pipe, start_node
from hil.rig.result import RigError, RunResult, sent_frames, trace_of
from hil.spec import RunSpec
from plant.runner import PREROLL_PERIODS

__all__ = ["run_processes"]

_RECORD_AFTER_DEATH_S = 0.5  # the plant runs on this long after the ECU dies (its fallback)
# Lock-step over our relay: the relay and the plant busy-poll this long before sleeping. A
# lock-step round trip is ~0.5 ms, so neither sleeps mid-run: a sleeping process costs a
# wake-up per hop (~35 us here) and comes back with cold caches (its Python runs ~1.6x
# slower). Best of five runs of 10 s of S1 with the nodes started by hand: 1.31 s wall
# without polling, 1.17 s with the relay polling, 1.09 s with the relay and the plant (0.6 s
# of it start-up). Two pollers leave the ECU the second core; three were 3x slower.
_LOCKSTEP_POLL_S = 0.002


def run_processes(spec: RunSpec, cal: Calibration, net: Network,
                  on_started: Callable[[dict[str, int]], None] | None,
                  progress: Callable[[float, float], None] | None) -> RunResult:
    """Run ``spec`` with each node a process; everything is stopped and closed on every exit
    path (Ctrl-C, SIGTERM and SIGHUP included: the CLI turns them into KeyboardInterrupt)."""
    run = _ProcessRun(spec, cal, net, progress)
    try:
        with run.resources:
            run.open_bus()
            failure = run.start_and_supervise(on_started)
    except KeyboardInterrupt:
        raise RigError("interrupted: every node stopped") from None
    result = run.result()
    if failure or result is None:
        raise RigError(failure or "plant wrote no record", result)
    early = result.early_end()
    if early and not spec.restart_ecu:
        raise RigError(early, result)
    return result


class _ProcessRun:
    """One run over processes: its broker, listener, pipes and children, closed together by
    :attr:`resources` (an ExitStack, last opened first closed)."""

    def __init__(self, spec: RunSpec, cal: Calibration, net: Network,
                 progress: Callable[[float, float], None] | None) -> None:
        self.spec, self.cal, self.net, self.progress = spec, cal, net, progress
        self.interface, self.channel = spec.bus.interface, spec.bus.channel
        self.resources = contextlib.ExitStack()
        self.broker: Broker | None = None
        self.broker_cpu_s: float | None = None
        self.counter = FrameCounter(net)
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.wall_s = 0.0
        # Everything the children read or write goes through pipes they inherit (/dev/fd/N):
        # the calibration, the per-run SecOC key, the run description, the plant's trace and
        # both nodes' counters. Nothing is on disk, so no exit path (a SIGKILL of this
        # process included) leaves a file.
        self.key_hex = secrets.token_bytes(16).hex() + "\n"
        self.pipes: list[int] = []  # write ends and read ends the children have not got yet
        self.resources.callback(self._close_pipes)
        self.trace_out, self.plant_out = Sink(self.pipes), Sink(self.pipes)
        self.ecu_outs: list[Sink] = []
        self.progress_fd = progress_pipe(self.pipes) if progress is not None else None

    def _close_pipes(self) -> None:
        for fd in self.pipes + ([self.progress_fd[0]] if self.progress_fd else []):
            os.close(fd)

    def open_bus(self) -> None:
        """The rig's own relay when no bus is given, and a logging listener if asked for."""
        mode = self.spec.mode
        if self.interface is None and self.channel is None:
            try:
                self.broker = Broker(poll_s=_LOCKSTEP_POLL_S if mode == "lockstep" else 0.0,
                                     realtime=mode == "realtime")
            except OSError as exc:
                raise RigError(str(exc)) from None
            self.resources.callback(self._close_broker)
            self.interface, self.channel = self.broker.interface, self.broker.channel
        if self.interface is not None and self.interface not in can.VALID_INTERFACES:
            raise RigError(f"interface {self.interface!r}: expected one of "
                           f"{', '.join(sorted(can.VALID_INTERFACES))}")
        if self.spec.live_port is not None:  # attached before the nodes start
            self._start_live()
        if self.spec.logs:  # a listener costs every frame a hop to one more process
            try:
                log_bus = open_bus(self.interface, self.channel)
            except BusOpenError as exc:
                raise RigError(str(exc)) from None
            self.resources.callback(close_bus, log_bus)
            notifier, self.counter, _ = listen(
                log_bus, self.net, self.spec.logs,
                self.cal.task_period_us * 1e-6 if mode == "lockstep" else None)
            self.resources.callback(quietly, notifier.stop)  # closes the log writers too

    def _start_live(self) -> None:
        """``hil live`` on this run's bus, with the open-loop run beside the acceleration;
        stopped with the run (:class:`hil.live.server.LiveProcess`)."""
        from hil.live.server import LiveProcess
        from hil.rig.mil import run_open_loop

        assert self.interface is not None and self.channel is not None
        options: dict[str, Any] = dict(self.spec.model_options)
        open_loop = run_open_loop(self.spec.scenario, **options).series
        try:
            live = LiveProcess(self.interface, self.channel, port=self.spec.live_port or 0,
                               periods="sync" if self.spec.mode == "lockstep" else "time",
                               open_loop=(open_loop["t_s"], open_loop["accel_m_s2"]))
        except HilError as exc:
            raise RigError(str(exc)) from None
        self.resources.callback(live.stop)

    def _close_broker(self) -> None:
        assert self.broker is not None
        self.broker_cpu_s = self.broker.cpu_s()
        self.broker.close()

    def _bus_args(self, node: str) -> list[str]:
        args = [*(["-i", self.interface] if self.interface else []),
                *(["-c", self.channel] if self.channel else [])]
        if self.interface == "relay":  # both nodes read between bursts: one write per burst
            args += ["--bus-option", "batch_tx=true"]
            if node == "plant" and self.spec.mode == "lockstep":
                args += ["--bus-option", f"poll_s={_LOCKSTEP_POLL_S}"]
        return args

    def ecu_command(self) -> list[str]:
        """Fresh pipes for every start (a restarted ECU reads them too)."""
        self.ecu_outs.append(Sink(self.pipes))
        return [sys.executable, "-m", "ecu", f"--{self.spec.mode}",
                "--calibration", pipe_with(self.cal.to_json(), self.pipes),
                "--key", pipe_with(self.key_hex, self.pipes),
                "--stats", self.ecu_outs[-1].path, *self._bus_args("ecu"), *self._xcp_args()]

    def _xcp_args(self) -> list[str]:
        """The ECU's XCP slave: keys from the user's key file, else from the per-run SecOC
        key (which no one outside the rig holds: calibration stays locked)."""
        if not self.spec.xcp:
            return []
        return ["--xcp-key", self.spec.xcp_key] if self.spec.xcp_key else ["--xcp"]

    def plant_command(self) -> list[str]:
        cmd = [sys.executable, "-m", "plant", f"--{self.spec.mode}",
               "--run", pipe_with(json.dumps(self.spec.plant_part()), self.pipes),
               "--period-ms", str(self.cal.task_period_us / 1000.0),
               "--preroll", str(PREROLL_PERIODS), "--wait-ecu", str(WAIT_ECU_S),
               "--trace", self.trace_out.path, "--stats", self.plant_out.path,
               "--key", pipe_with(self.key_hex, self.pipes), *self._bus_args("plant")]
        if self.progress_fd is not None:
            cmd += ["--progress", self.progress_fd[1]]
        if self.spec.pace:
            cmd += ["--pace", str(self.spec.pace)]
        return cmd

    def start_and_supervise(self, on_started: Callable[[dict[str, int]], None] | None
                            ) -> str | None:
        """Start both nodes and wait for the end of the run; the failure, if any."""
        if self.spec.keep_awake and self.spec.mode == "realtime":  # before the nodes start
            self.resources.enter_context(KeepAwake())
        self.resources.callback(self._stop_children)
        t0 = time.perf_counter()
        self.procs["plant"] = start_node(self.plant_command(), self.pipes)
        self.procs["ecu"] = start_node(self.ecu_command(), self.pipes)
        if on_started is not None:
            on_started({name: p.pid for name, p in self.procs.items()})
        restart = (lambda: start_node(self.ecu_command(), self.pipes)) \
            if self.spec.restart_ecu else None
        failure = _supervise(self.procs, self.broker, restart, self._tick)
        self.wall_s = time.perf_counter() - t0
        return failure

    def _stop_children(self) -> None:
        _stop(*self.procs.values())

    def _tick(self) -> None:
        if self.progress is not None and self.progress_fd is not None:
            sim_s = latest_progress(self.progress_fd[0])
            if sim_s is not None:
                self.progress(sim_s, self.spec.scenario.duration_s)

    def result(self) -> RunResult | None:
        """What the plant and the (latest) ECU wrote, once every child is gone."""
        trace_bytes, plant_bytes = self.trace_out.collect(), self.plant_out.collect()
        ecu_bytes = [b for b in (o.collect() for o in self.ecu_outs) if b]
        if not (trace_bytes and plant_bytes):
            return None
        arrays = dict(np.load(io.BytesIO(trace_bytes)))
        plant_stats = json.loads(plant_bytes)
        ecu_stats = json.loads(ecu_bytes[-1]) if ecu_bytes else {}
        frames = self.counter.frames if self.spec.logs else sent_frames(plant_stats, ecu_stats)
        result = RunResult(trace_of(self.spec.scenario, arrays), self.spec.mode,
                           self.interface or "config", self.wall_s, frames, plant_stats,
                           ecu_stats, list(self.spec.logs))
        if self.broker_cpu_s is not None and self.wall_s > 0.0:  # start-up included
            result.broker = {"cpu_s": self.broker_cpu_s,
                             "cpu_pct": 100.0 * self.broker_cpu_s / self.wall_s}
        return result


def _supervise(procs: dict[str, subprocess.Popen[bytes]], broker: Broker | None,
               restart: Callable[[], subprocess.Popen[bytes]] | None = None,
               tick: Callable[[], None] | None = None) -> str | None:
    """Wait for the plant to finish; a dead ECU (unless it may be restarted once) or broker
    stops the run. Returns the failure."""
    plant, ecu = procs["plant"], procs["ecu"]
    while True:
        code = plant.poll()
        if code is not None:
            if code != 0:
                return f"plant process exited with {_describe(code)}"
            try:
                ecu.wait(10.0)
            except subprocess.TimeoutExpired:
                return "ECU process did not stop after the end of the run"
            return None if ecu.returncode == 0 else \
                f"ECU process exited with {_describe(ecu.returncode)}"
        code = ecu.poll()
        if code is not None and code != 0 and restart is not None:
            ecu = procs["ecu"] = restart()
            restart = None
            continue
        if code is not None and code != 0:  # 0: it saw the end-of-run sync first
            try:  # let the plant record its safe-default reaction before stopping it
                plant.wait(_RECORD_AFTER_DEATH_S)
            except subprocess.TimeoutExpired:
                pass
            _stop(plant)
            return f"ECU process died ({_describe(code)}) before the run ended"
        if broker is not None and not broker.alive():
            return "broker process died"
        try:
            plant.wait(0.05)  # wakes at once when the plant exits
        except subprocess.TimeoutExpired:
            pass
        if tick is not None:
            tick()


def _stop(*procs: subprocess.Popen[bytes], grace_s: float = 5.0) -> None:
    """SIGTERM to each process still running, then SIGKILL to any still running ``grace_s``
    later. They stop side by side: a stop costs the slowest node's, not their sum."""
    running = [p for p in procs if p.poll() is None]
    for p in running:
        p.terminate()
    deadline = time.monotonic() + grace_s
    for p in running:
        try:
            p.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _describe(code: int) -> str:
    return f"signal {-code}" if code < 0 else f"status {code}"
