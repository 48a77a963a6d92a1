"""The rig: plant and ECU nodes on a real python-can bus, supervised, logged.

* ``virtual``: both nodes as threads of this process on one virtual channel (python-can's
  virtual bus does not cross processes).
* no interface given: a loopback broker (``hil.broker.Broker``: our frame relay,
  ``interface="hil"``) is started and both nodes run as separate processes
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

import contextlib
import io
import json
import os
import secrets
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from dbc.bus import BusOpenError, open_bus
from dbc.network import Network, load_network
from dbc.secoc import SecOCKey, SecOCReceiver, SecOCSender
from ecu.calibration import Calibration
from ecu.node import EcuNode
from hil.broker import Broker
from hil.bustime import BusTimeStamper
from hil.errors import HilError
from hil.faults import Fault, FaultyBus, parse_fault
from hil.keepawake import KeepAwake
from hil.mil import Trace
from hil.spec import RunSpec
from plant.node import NodeError, PlantNode
from plant.runner import PREROLL_PERIODS, PlantRunner
from plant.scenario import Scenario

__all__ = ["RigError", "RigResult", "close_bus", "run_rig"]

_RECORD_AFTER_DEATH_S = 0.5  # the plant runs on this long after the ECU dies (its fallback)
# Lock-step over our relay: the relay and the plant busy-poll this long before sleeping. A
# lock-step round trip is ~0.5 ms, so neither sleeps mid-run: a sleeping process costs a
# wake-up per hop (~35 us here) and comes back with cold caches (its Python runs ~1.6x
# slower). Best of five runs of 10 s of S1 with the nodes started by hand: 1.31 s wall
# without polling, 1.17 s with the relay polling, 1.09 s with the relay and the plant (0.6 s
# of it start-up). Two pollers leave the ECU the second core; three were 3x slower.
_LOCKSTEP_POLL_S = 0.002
# Real time: the plant starts its clock only once our ECU answers its probe (at most this
# long: a slow machine starting two Python processes), so the pre-roll is the ECU's too.
_WAIT_ECU_S = 30.0


class RigError(HilError):
    """A node died, the bus failed, or the run was interrupted. ``result`` holds what the
    plant recorded up to then, when it could write it."""

    def __init__(self, message: str, result: RigResult | None = None) -> None:
        super().__init__(message)
        self.result = result


@dataclass
class RigResult:
    trace: Trace
    mode: str
    interface: str
    wall_s: float
    frames: dict[str, int]
    plant: dict[str, Any]
    ecu: dict[str, Any]
    logs: list[str] = field(default_factory=list)
    broker: dict[str, Any] = field(default_factory=dict)  # cpu_s, cpu_pct (a rig-run broker)

    def error_counts(self) -> dict[str, int]:
        """Every error counter of the run, by name; all 0 on a clean run (no ``--fault``):
        the ECU's E2E results other than OK per message (lost frames, repeats, sequence,
        CRC, length, timeouts), unknown frames on either node, and the plant's rejected,
        unauthenticated or missing requests (safe-default periods)."""
        out: dict[str, int] = {}
        for msg, counts in self.ecu.get("e2e", {}).items():
            for status, n in counts.items():
                if status != "ok":
                    out[f"ecu.{msg}.{status}"] = n
        p = self.plant
        for key in ("request_e2e_errors", "requests_rejected", "safe_default_periods",
                    "unknown_frames"):
            out[f"plant.{key}"] = int(p.get(key, 0))
        # not "unsynchronised": requests heard before the plant knew any freshness are its
        # start-up state (as E2E's no-data), never an attack or a loss
        for key in ("mac_failures", "replays", "locked_out"):
            out[f"plant.secoc.{key}"] = int(p.get("secoc", {}).get(key, 0))
        out["ecu.unknown_frames"] = int(self.ecu.get("unknown_frames", 0))
        return out

    def host_stall_ms(self) -> float:
        """The longest either node was late (ms): a stall of the machine, not of the rig,
        when it nears the E2E timeout (3 cycles: 30 ms)."""
        ecu_late = (self.ecu.get("jitter_ms") or {}).get("max") or 0.0
        return max(float(self.plant.get("max_lateness_ms", 0.0)), float(ecu_late))

    def bus_figures(self) -> dict[str, Any]:
        return {"interface": self.interface, "mode": self.mode, "wall_s": self.wall_s,
                "realtime_factor": self.trace.scenario.duration_s / self.wall_s,
                "frames": self.frames, "plant": {k: v for k, v in self.plant.items()
                                                 if k != "clamp_requests_raw"},
                "ecu": {k: v for k, v in self.ecu.items()
                        if k not in ("requests_raw", "modes")}, "broker": self.broker}


class _Counter(can.Listener):
    def __init__(self, net: Network) -> None:
        self.net = net
        self.frames: dict[str, int] = {}
        self.error: Exception | None = None

    def on_error(self, exc: Exception) -> None:
        """The listening bus failed (its broker died): stop listening, the supervisor
        reports the dead process."""
        self.error = exc

    def on_message_received(self, msg: can.Message) -> None:
        spec = self.net.by_id.get(msg.arbitration_id)
        name = spec.name if spec else f"0x{msg.arbitration_id:X}"
        self.frames[name] = self.frames.get(name, 0) + 1


def _writers(logs: Sequence[str], net: Network, bus_time_period_s: float | None) -> list[Any]:
    """python-can's writers for ``logs``; in lock-step behind one :class:`BusTimeStamper`
    (frames stamped on the bus's clock, not the compressed wall clock)."""
    writers: list[Any] = []
    for path in logs:
        try:
            writers.append(can.Logger(path))
        except Exception as exc:  # noqa: BLE001 - python-can raises several kinds
            for w in writers:
                w.stop()
            raise RigError(f"--log {path}: cannot write it ({exc})") from None
    if writers and bus_time_period_s is not None:
        return [BusTimeStamper(writers, net, bus_time_period_s)]
    return writers


def _listen(bus: can.BusABC, net: Network, logs: Sequence[str],
            bus_time_period_s: float | None = None) -> tuple[can.Notifier, _Counter, list[Any]]:
    counter = _Counter(net)
    writers = _writers(logs, net, bus_time_period_s)
    return can.Notifier(bus, [counter, *writers], timeout=0.05), counter, writers


def run_rig(spec: RunSpec, *, on_started: Callable[[dict[str, int]], None] | None = None,
            progress: Callable[[float, float], None] | None = None) -> RigResult:
    """Run ``spec`` (lock-step or real time) on the rig. ``on_started`` gets the child
    processes' pids; ``progress(sim_s, duration_s)`` is called as the run advances."""
    cal, scenario, bus = spec.calibration, spec.scenario, spec.bus
    if cal is None:
        raise RigError("the rig needs the ECU: use --mil for --no-control runs")
    if spec.mode not in ("lockstep", "realtime"):
        raise RigError(f"mode {spec.mode!r}: expected lockstep or realtime")
    net = load_network()
    faults = [parse_fault(f) for f in spec.faults]
    if faults and not (bus.interface == "virtual" and spec.mode == "lockstep"):
        raise RigError("--fault: expected --lockstep -i virtual (the injector sits in the "
                       "single-threaded rig)")
    if bus.interface == "virtual":
        # no trailing digits: BLF writers turn them into a 16-bit channel number
        on_sim = None if progress is None else (
            lambda sim_s: progress(sim_s, scenario.duration_s))
        return _run_threads(scenario, cal, spec.mode,
                            bus.channel or f"hil-{uuid.uuid4().hex[:8]}-bus", net, spec.logs,
                            spec.model_options, faults, on_sim)
    return _run_processes(spec, cal, net, on_started, progress)


def _trace(scenario: Scenario, arrays: dict[str, np.ndarray]) -> Trace:
    return Trace(scenario=scenario, gear=scenario.gear, series=dict(arrays))


def _run_threads(scenario: Scenario, cal: Calibration, mode: str, channel: str, net: Network,
                 logs: Sequence[str], model_options: dict[str, Any],
                 faults: Sequence[Fault] = (),
                 progress: Callable[[float], None] | None = None) -> RigResult:
    plant_bus = can.Bus(interface="virtual", channel=channel)
    ecu_bus = can.Bus(interface="virtual", channel=channel)
    if mode == "lockstep":
        # a listener doubles the virtual bus's work (it copies every frame per receiver):
        # only when logs are written or faults make the nodes' own counts untrue
        log_bus = can.Bus(interface="virtual", channel=channel) if logs or faults else None
        return _run_one_thread(scenario, cal, net, logs, model_options,
                               (plant_bus, ecu_bus, log_bus), faults, progress)
    # real time: the ECU in a thread of its own, a listener counts (and logs) the frames
    log_bus = can.Bus(interface="virtual", channel=channel)
    notifier, counter, _ = _listen(log_bus, net, logs)
    runner = PlantRunner(scenario, network=net, **model_options)
    period = runner.steps_per(cal.task_period_us * 1e-6)
    key = SecOCKey(secrets.token_bytes(16))
    plant = PlantNode(runner, plant_bus, net, period, secoc=SecOCReceiver(key, net),
                      progress=progress)
    ecu = EcuNode(cal, ecu_bus, net, SecOCSender(key, net))
    errors: list[BaseException] = []

    def ecu_main() -> None:
        try:
            ecu.run_realtime()
        except BaseException as exc:  # noqa: BLE001 - reported by the harness
            errors.append(exc)

    thread = threading.Thread(target=ecu_main, name="ecu", daemon=True)
    t0 = time.perf_counter()
    thread.start()
    try:
        plant.run_realtime(wait_ecu_s=_WAIT_ECU_S)
    except NodeError as exc:
        raise RigError(f"plant: {exc}") from None
    finally:
        wall = time.perf_counter() - t0
        thread.join(10.0)
        notifier.stop()  # stops (and closes) the log writers too
        for b in (plant_bus, ecu_bus, log_bus):
            b.shutdown()
    if errors:
        raise RigError(f"ECU thread failed: {errors[0]!r}")
    return RigResult(_trace(scenario, runner.arrays()), mode, "virtual", wall, counter.frames,
                     plant.report(), ecu.report(), list(logs))


def _run_one_thread(scenario: Scenario, cal: Calibration, net: Network, logs: Sequence[str],
                    model_options: dict[str, Any],
                    buses: tuple[can.BusABC, can.BusABC, can.BusABC | None],
                    faults: Sequence[Fault] = (),
                    progress: Callable[[float], None] | None = None) -> RigResult:
    """Lock-step on ``virtual`` without threads: lock-step is sequential by definition, so the
    plant hands the turn to the ECU (and the logger) while it waits, and no frame costs a
    thread switch. Same frames, same bus, same results as the threaded form. Without a
    ``log_bus`` the frame counts are what the nodes sent."""
    plant_bus, ecu_bus, log_bus = buses
    open_buses = [b for b in buses if b is not None]
    counter = _Counter(net)
    listeners: list[Any] = [counter]
    try:
        listeners += _writers(logs, net, cal.task_period_us * 1e-6)
    except RigError:
        for b in open_buses:
            b.shutdown()
        raise
    runner = PlantRunner(scenario, network=net, **model_options)
    period = runner.steps_per(cal.task_period_us * 1e-6)
    key = SecOCKey(secrets.token_bytes(16))
    injectors: list[FaultyBus] = []
    if faults:
        def clock() -> float:
            return runner.t_s
        injectors = [FaultyBus(plant_bus, faults, clock, net, seed=1),
                     FaultyBus(ecu_bus, faults, clock, net, seed=2)]
        plant_bus, ecu_bus = injectors[0], injectors[1]
    ecu = EcuNode(cal, ecu_bus, net, SecOCSender(key, net))

    def drain_log() -> None:
        while log_bus is not None and (msg := log_bus.recv(timeout=0.0)) is not None:
            for listener in listeners:
                listener.on_message_received(msg)

    def service() -> None:
        ecu.poll_lockstep()
        drain_log()

    plant = PlantNode(runner, plant_bus, net, period, service=service,
                      secoc=SecOCReceiver(key, net), progress=progress)
    t0 = time.perf_counter()
    try:
        plant.run_lockstep(PREROLL_PERIODS)
        service()
    except NodeError as exc:
        raise RigError(f"plant: {exc}") from None
    finally:
        wall = time.perf_counter() - t0
        drain_log()
        for listener in listeners[1:]:
            listener.stop()
        for b in [*injectors, *open_buses]:
            b.shutdown()
    plant_stats = plant.report()
    if injectors:
        plant_stats["injected"] = {
            "dropped": sum(i.stats.dropped for i in injectors),
            "altered": sum(i.stats.altered for i in injectors),
            "extra": sum(i.stats.extra for i in injectors)}
    ecu_stats = ecu.report()
    frames = counter.frames if log_bus is not None else _sent_frames(plant_stats, ecu_stats)
    return RigResult(_trace(scenario, runner.arrays()), "lockstep", "virtual", wall,
                     frames, plant_stats, ecu_stats, list(logs))


def _sent_frames(*node_stats: dict[str, Any]) -> dict[str, int]:
    """Frame counts per message from what the nodes say they sent (no listener on the bus)."""
    return {name: n for stats in node_stats for name, n in stats.get("sent", {}).items()}


def _stop(proc: subprocess.Popen[bytes], grace_s: float = 5.0) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def close_bus(bus: can.BusABC) -> None:
    """Shut a bus down even if its transport is gone (python-can-remote raises then). If the
    bus's own shutdown fails, python-can's base shutdown still marks it finished (public API),
    so its destructor does not try again during garbage collection."""
    try:
        bus.shutdown()
    except Exception:  # noqa: BLE001
        can.BusABC.shutdown(bus)


def _quietly(close: Callable[[], object]) -> None:
    """Clean-up after a failure must not raise over the failure (a bus whose broker died
    raises on shutdown)."""
    try:
        close()
    except Exception:  # noqa: BLE001
        pass


def _describe(code: int) -> str:
    return f"signal {-code}" if code < 0 else f"status {code}"


def _run_processes(spec: RunSpec, cal: Calibration, net: Network,
                   on_started: Callable[[dict[str, int]], None] | None,
                   progress: Callable[[float, float], None] | None) -> RigResult:
    scenario, mode, logs = spec.scenario, spec.mode, spec.logs
    interface, channel = spec.bus.interface, spec.bus.channel
    keep_awake = spec.keep_awake and mode == "realtime"
    broker: Broker | None = None
    broker_cpu_s: float | None = None
    wall = 0.0
    awake = contextlib.ExitStack()  # the keep-awake loops, when asked for
    procs: dict[str, subprocess.Popen[bytes]] = {}
    log_bus: can.BusABC | None = None
    notifier = None
    # Everything the children read or write goes through pipes they inherit (/dev/fd/N): the
    # calibration, the per-run SecOC key, the plant's trace and both nodes' counters. No
    # file is ever on disk, so no exit path (a SIGKILL of this process included) leaves one.
    key_hex = secrets.token_bytes(16).hex() + "\n"
    cal_json = cal.to_json()
    pipes: list[int] = []
    progress_fd: tuple[int, int] | None = None
    trace_out, plant_out = _Sink(pipes), _Sink(pipes)
    ecu_outs: list[_Sink] = []
    try:
        if interface is None and channel is None:
            try:
                broker = Broker(poll_s=_LOCKSTEP_POLL_S if mode == "lockstep" else 0.0,
                                realtime=mode == "realtime")
            except OSError as exc:
                raise RigError(str(exc)) from None
            interface, channel = broker.interface, broker.channel
        if interface is not None and interface not in can.VALID_INTERFACES:
            raise RigError(f"interface {interface!r}: expected one of "
                           f"{', '.join(sorted(can.VALID_INTERFACES))}")
        counter = _Counter(net)
        if logs:  # a listener costs every frame a hop to one more process: only when logging
            try:
                log_bus = open_bus(interface, channel)
            except BusOpenError as exc:
                raise RigError(str(exc)) from None
            notifier, counter, _ = _listen(
                log_bus, net, logs, cal.task_period_us * 1e-6 if mode == "lockstep" else None)
        bus_args = [a for a in (["-i", interface] if interface else []) +
                    (["-c", channel] if channel else [])]
        if interface == "hil":  # both nodes read between bursts: one write per burst
            bus_args += ["--bus-option", "batch_tx=true"]
        plant_poll = ["--bus-option", f"poll_s={_LOCKSTEP_POLL_S}"] if \
            interface == "hil" and mode == "lockstep" else []
        flag = f"--{mode}"
        period_ms = cal.task_period_us / 1000.0

        def ecu_cmd() -> list[str]:  # fresh pipes for every start (a restart reads them too)
            ecu_outs.append(_Sink(pipes))
            return [sys.executable, "-m", "ecu", "--calibration", _pipe(cal_json, pipes),
                    flag, "--key", _pipe(key_hex, pipes), "--stats", ecu_outs[-1].path,
                    *bus_args]
        progress_fd = _progress_pipe(pipes) if progress is not None else None
        plant_cmd = [sys.executable, "-m", "plant", "--run",
                     _pipe(json.dumps(spec.plant_part()), pipes), flag, "--period-ms",
                     str(period_ms), "--preroll", str(PREROLL_PERIODS),
                     "--wait-ecu", str(_WAIT_ECU_S),
                     "--trace", trace_out.path, "--stats", plant_out.path,
                     "--key", _pipe(key_hex, pipes),
                     *bus_args, *plant_poll]
        if progress_fd is not None:
            plant_cmd += ["--progress-fd", str(progress_fd[1])]
        if keep_awake:  # CPUs awake before the nodes start
            awake.enter_context(KeepAwake())
        t0 = time.perf_counter()
        procs["plant"] = _start(plant_cmd, pipes)
        procs["ecu"] = _start(ecu_cmd(), pipes)
        if on_started is not None:
            on_started({name: p.pid for name, p in procs.items()})
        restart = (lambda: _start(ecu_cmd(), pipes)) if spec.restart_ecu else None
        def tick() -> None:
            if progress is not None and progress_fd is not None:
                sim_s = _latest_progress(progress_fd[0])
                if sim_s is not None:
                    progress(sim_s, scenario.duration_s)

        failure = _supervise(procs, broker, restart, tick)
        wall = time.perf_counter() - t0
    except KeyboardInterrupt:
        raise RigError("interrupted: every node stopped") from None
    finally:
        for p in procs.values():
            _stop(p)
        for fd in pipes + ([progress_fd[0]] if progress_fd is not None else []):
            os.close(fd)
        awake.close()
        if notifier is not None:
            _quietly(notifier.stop)  # stops (and closes) the log writers too
        if log_bus is not None:
            close_bus(log_bus)
        if broker is not None:
            broker_cpu_s = broker.cpu_s()
            broker.close()
    result = None
    trace_bytes, plant_bytes = trace_out.collect(), plant_out.collect()
    ecu_bytes = [b for b in (o.collect() for o in ecu_outs) if b]  # the latest ECU's counts
    if trace_bytes and plant_bytes:
        arrays = dict(np.load(io.BytesIO(trace_bytes)))
        plant_stats = json.loads(plant_bytes)
        ecu_stats = json.loads(ecu_bytes[-1]) if ecu_bytes else {}
        frames = counter.frames if logs else _sent_frames(plant_stats, ecu_stats)
        result = RigResult(_trace(scenario, arrays), mode, interface or "config", wall,
                           frames, plant_stats, ecu_stats, list(logs))
        if broker_cpu_s is not None and wall > 0.0:  # start-up included (it is small)
            result.broker = {"cpu_s": broker_cpu_s, "cpu_pct": 100.0 * broker_cpu_s / wall}
    if failure or result is None:
        raise RigError(failure or "plant wrote no record", result)
    return result


def _pipe(text: str, pipes: list[int]) -> str:
    """A pipe holding ``text`` for a child to read as a file (``/dev/fd/N``); its read end is
    kept in ``pipes`` until the child has started."""
    data = text.encode()
    if len(data) > 60_000:  # the pipe's buffer (64 KiB on Linux): one write, no reader yet
        raise RigError(f"{len(data)} bytes for a child's pipe: expected at most 60000")
    read_fd, write_fd = os.pipe()
    try:
        os.write(write_fd, data)
    finally:
        os.close(write_fd)
    pipes.append(read_fd)
    return f"/dev/fd/{read_fd}"


class _Sink:
    """A pipe a child writes one output file into (its ``path``, ``/dev/fd/N``), read here
    by a thread until the child closes it: a run's trace never touches the disk. The write
    end is in ``pipes`` until the child has it."""

    def __init__(self, pipes: list[int]) -> None:
        self._read_fd, write_fd = os.pipe()
        pipes.append(write_fd)
        self.path = f"/dev/fd/{write_fd}"
        self._data = bytearray()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        try:
            while chunk := os.read(self._read_fd, 1 << 20):
                self._data += chunk
        finally:
            os.close(self._read_fd)

    def collect(self, timeout_s: float = 30.0) -> bytes:
        """What the child wrote (empty if it wrote nothing); call once every writer is
        gone (the children have exited, the write end here is closed)."""
        self._thread.join(timeout_s)
        return bytes(self._data)


def _progress_pipe(pipes: list[int]) -> tuple[int, int]:
    """(read end, write end) of the plant's progress pipe: the write end goes to the plant
    (kept in ``pipes`` until it has started), the read end stays here, non-blocking."""
    read_fd, write_fd = os.pipe()
    os.set_blocking(read_fd, False)
    pipes.append(write_fd)
    return read_fd, write_fd


def _latest_progress(fd: int) -> float | None:
    """The latest simulation time the plant wrote, if it wrote one since the last call."""
    latest = None
    while True:
        try:
            chunk = os.read(fd, 4096)
        except BlockingIOError:
            return latest
        if not chunk:  # the plant closed it (it ended)
            return latest
        lines = chunk.decode(errors="replace").split()
        if lines:
            try:
                latest = float(lines[-1])
            except ValueError:
                pass


def _start(cmd: list[str], pipes: list[int]) -> subprocess.Popen[bytes]:
    """Start a node with the pipes its command names; the parent's ends close once it has
    them (a restart gets fresh ones)."""
    named = {a for a in cmd if a.startswith("/dev/fd/")} | {
        f"/dev/fd/{v}" for k, v in zip(cmd, cmd[1:], strict=False) if k == "--progress-fd"}
    wanted = [fd for fd in pipes if f"/dev/fd/{fd}" in named]
    try:
        return subprocess.Popen(cmd, pass_fds=wanted)
    finally:
        for fd in wanted:
            os.close(fd)
            pipes.remove(fd)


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
