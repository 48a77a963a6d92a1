"""Both nodes in this process on python-can's ``virtual`` bus: lock-step in one thread (the
plant hands the turn to the ECU while it waits), real time with the ECU in a thread."""

from __future__ import annotations

import secrets
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import can

from dbc.network import Network
from dbc.secoc import SecOCKey, SecOCReceiver, SecOCSender
from ecu.calibration import Calibration
from ecu.node import EcuNode
from hil.rig.faults import Fault, FaultyBus
from hil.rig.listen import FrameCounter, listen, log_writers
from hil.rig.result import RigError, RunResult, sent_frames, trace_of
from plant.compiled import use_compiled
from plant.node import NodeError, PlantNode
from plant.runner import PREROLL_PERIODS, PlantRunner
from plant.scenario import Scenario

__all__ = ["WAIT_ECU_S", "run_virtual"]


def _node_runner(scenario: Scenario, net: Network, options: dict[str, Any]) -> PlantRunner:
    """The plant node's runner: a rig's node runs the Python plant unless asked
    (``plant.compiled.use_compiled``)."""
    return PlantRunner(scenario, network=net, compiled=use_compiled(0, node=True), **options)

# Real time: the plant starts its clock only once our ECU answers its probe (at most this
# long: a slow machine starting two Python processes), so the pre-roll is the ECU's too.
WAIT_ECU_S = 30.0


def run_virtual(scenario: Scenario, cal: Calibration, mode: str, channel: str, net: Network,
                logs: Sequence[str], model_options: dict[str, Any],
                faults: Sequence[Fault] = (),
                progress: Callable[[float], None] | None = None) -> RunResult:
    """Both nodes on virtual ``channel`` in this process (``progress(sim_s)`` per period)."""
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
    notifier, counter, _ = listen(log_bus, net, logs)
    runner = _node_runner(scenario, net, model_options)
    period = runner.steps_per(cal.task_period_us * 1e-6)
    key = SecOCKey(secrets.token_bytes(16))
    plant = PlantNode(runner, plant_bus, net, period, secoc=SecOCReceiver(key),
                      signer=SecOCSender(key),
                      progress=progress)
    ecu = EcuNode(cal, ecu_bus, net, SecOCSender(key), SecOCReceiver(key))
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
        plant.run_realtime(wait_ecu_s=WAIT_ECU_S)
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
    return RunResult(trace_of(scenario, runner.arrays()), mode, "virtual", wall, counter.frames,
                     plant.report(), ecu.report(), list(logs))


def _run_one_thread(scenario: Scenario, cal: Calibration, net: Network, logs: Sequence[str],
                    model_options: dict[str, Any],
                    buses: tuple[can.BusABC, can.BusABC, can.BusABC | None],
                    faults: Sequence[Fault] = (),
                    progress: Callable[[float], None] | None = None) -> RunResult:
    """Lock-step on ``virtual`` without threads: lock-step is sequential by definition, so the
    plant hands the turn to the ECU (and the logger) while it waits, and no frame costs a
    thread switch. Same frames, same bus, same results as the threaded form. Without a
    ``log_bus`` the frame counts are what the nodes sent."""
    plant_bus, ecu_bus, log_bus = buses
    open_buses = [b for b in buses if b is not None]
    counter = FrameCounter(net)
    listeners: list[Any] = [counter]
    try:
        listeners += log_writers(logs, net, cal.task_period_us * 1e-6)
    except RigError:
        for b in open_buses:
            b.shutdown()
        raise
    runner = _node_runner(scenario, net, model_options)
    period = runner.steps_per(cal.task_period_us * 1e-6)
    key = SecOCKey(secrets.token_bytes(16))
    injectors = _injectors(plant_bus, ecu_bus, faults, runner, net)
    if injectors:
        plant_bus, ecu_bus = injectors[0], injectors[1]
    ecu = EcuNode(cal, ecu_bus, net, SecOCSender(key), SecOCReceiver(key))

    def drain_log() -> None:
        while log_bus is not None and (msg := log_bus.recv(timeout=0.0)) is not None:
            for listener in listeners:
                listener.on_message_received(msg)

    def service() -> None:
        ecu.poll_lockstep()
        drain_log()

    plant = PlantNode(runner, plant_bus, net, period, service=service,
                      secoc=SecOCReceiver(key), progress=progress,
                      signer=SecOCSender(key))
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
        plant_stats["injected"] = {kind: sum(getattr(i.stats, kind) for i in injectors)
                                   for kind in ("dropped", "altered", "extra")}
    ecu_stats = ecu.report()
    frames = counter.frames if log_bus is not None else sent_frames(plant_stats, ecu_stats)
    return RunResult(trace_of(scenario, runner.arrays()), "lockstep", "virtual", wall,
                     frames, plant_stats, ecu_stats, list(logs))


def _injectors(plant_bus: can.BusABC, ecu_bus: can.BusABC, faults: Sequence[Fault],
               runner: PlantRunner, net: Network) -> list[FaultyBus]:
    """The fault injectors in front of each node's bus, on simulation time (none without
    faults)."""
    if not faults:
        return []

    def clock() -> float:
        return runner.t_s

    return [FaultyBus(plant_bus, faults, clock, net, seed=1),
            FaultyBus(ecu_bus, faults, clock, net, seed=2)]
