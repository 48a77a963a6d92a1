"""``python -m plant``: the plant node (real-time simulator) on a python-can bus.

    python -m plant SCENARIO [--lockstep|--realtime] [-i INTERFACE] [-c CHANNEL]
                    [--bus-option NAME=VALUE ...] [--gear N] [--param NAME=VALUE ...]
                    [--period-ms 10] [--preroll N] [--wait-ecu S] [--trace FILE.npz]
                    [--stats FILE.json]

Writes the per-step truth (``--trace``) and the node's counters (``--stats``) when the run
ends, also on SIGTERM or Ctrl-C. Exit status: 0 done, 2 bad input, 3 the ECU stopped answering.
"""

from __future__ import annotations

import canlink.nodestart  # noqa: F401 - first of all: see its docstring

# isort: split
import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from canlink.bus import BusOpenError, add_bus_arguments, open_bus, parse_bus_options
from canlink.realtime import CpuMeter, ParentWatch, StopRequestedError, run_node
from dbc.network import load_network
from dbc.secoc import SecOCError, SecOCKey, SecOCReceiver, SecOCSender
from plant.compiled import use_compiled
from plant.node import NodeError, PlantNode
from plant.options import MODEL_PARAMS, PLANT_PARAMS, SCENARIO_PARAMS, ParamError, parse_items
from plant.runner import PREROLL_PERIODS, PlantRunner
from plant.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict


def _scenario(args: argparse.Namespace, model_over: dict[str, Any]
              ) -> tuple[Scenario, dict[str, Any]]:
    """The scenario and model options: from ``--run`` (the harness's description, options
    given by ``--param`` on top) or a scenario by name or path."""
    if (args.run is None) == (args.scenario is None):
        raise ScenarioError("expected a SCENARIO or --run FILE (one of them)")
    if args.scenario is not None:
        return load_scenario(args.scenario), model_over
    try:
        with open(args.run, encoding="utf-8") as fh:
            run = json.load(fh)
    except OSError as exc:
        raise ScenarioError(f"--run {args.run}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"--run {args.run}: not valid JSON ({exc})") from None
    if not isinstance(run, dict) or "scenario" not in run:
        raise ScenarioError(f"--run {args.run}: expected a JSON object with a scenario")
    return scenario_from_dict(run["scenario"]), {**run.get("model_options", {}), **model_over}


def _overrides(items: Sequence[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(scenario, model) overrides from --param items, read with the plant's one table."""
    values = parse_items(items, PLANT_PARAMS)
    if values.get("input_delay_s"):
        raise ParamError("--param input_delay_s: expected an in-process run (hil run --mil); "
                         "the plant node's delay is the bus's")
    return ({k: v for k, v in values.items() if k in SCENARIO_PARAMS},
            {k: v for k, v in values.items() if k in MODEL_PARAMS})


def _progress_writer(path: str) -> Callable[[float], None]:
    """A progress callback writing ``t\n`` to ``path`` (a pipe) every 0.25 simulated
    seconds; never blocks the run (a reader that falls behind loses lines, not time)."""
    fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
    last = [-1.0]

    def write(sim_s: float) -> None:
        if sim_s - last[0] >= 0.25:
            last[0] = sim_s
            try:
                os.write(fd, f"{sim_s:.3f}\n".encode())
            except (BlockingIOError, BrokenPipeError):
                pass

    return write


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(_main, argv)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m plant", description="plant node")
    ap.add_argument("scenario", nargs="?",
                    help="a shipped scenario's name or a .toml path (or give --run)")
    ap.add_argument("--run", metavar="FILE",
                    help="the run as the harness describes it (JSON: scenario and model "
                         "options, a RunSpec's plant part; read from a pipe by the rig)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="mode", action="store_const", const="lockstep")
    mode.add_argument("--realtime", dest="mode", action="store_const", const="realtime")
    add_bus_arguments(ap)
    ap.add_argument("--gear", type=int)
    ap.add_argument("--param", action="append", default=[])
    ap.add_argument("--period-ms", type=float, default=10.0, help="ECU period (lock-step)")
    ap.add_argument("--pace", type=float, default=0.0, metavar="X",
                    help="lock-step: at most X times real time (default 0: flat out)")
    ap.add_argument("--preroll", type=int, default=PREROLL_PERIODS,
                    help=f"lock-step pre-roll syncs (default {PREROLL_PERIODS})")
    ap.add_argument("--wait-ecu", type=float, default=0.0, metavar="S",
                    help="real time: first wait up to S s for an ECU that answers the harness "
                         "probe (our ECU does; default 0: start at once)")
    ap.add_argument("--trace", help="write the per-step truth here (.npz)")
    ap.add_argument("--stats", help="write the node's counters here (.json)")
    ap.add_argument("--key", help="SecOC key file: accept only authenticated requests (the "
                    "frames the DBC declares secured)")
    ap.add_argument("--progress", metavar="FILE",
                    help="write the simulation time (s, one line) to this pipe every 0.25 "
                         "simulated seconds (the harness's progress line)")
    ap.set_defaults(mode="realtime")
    return ap


def _main(argv: Sequence[str] | None, watch: ParentWatch) -> int:
    args = _parser().parse_args(argv)
    try:
        scen_over, model_over = _overrides(args.param)
        if args.gear is not None:
            scen_over["gear"] = args.gear
        scenario, model_over = _scenario(args, model_over)
        if scen_over:
            scenario = scenario.with_overrides(**scen_over)
        net = load_network()
        runner = PlantRunner(scenario, network=net, compiled=use_compiled(0, node=True),
                             **model_over)
        key = SecOCKey.load(args.key) if args.key else None
        bus = open_bus(args.interface, args.channel,
                       **parse_bus_options(args.bus_option))
        period_steps = runner.steps_per(args.period_ms * 1e-3)
    except (ScenarioError, BusOpenError, ValueError, SecOCError) as exc:
        print(f"plant: error: {exc}", file=sys.stderr)
        return 2
    if key is None:
        print("plant: warning: no --key: secured frames are not authenticated",
              file=sys.stderr)
    node = PlantNode(runner, bus, net, period_steps, secoc=SecOCReceiver(key) if key else None,
                     progress=_progress_writer(args.progress) if args.progress else None,
                     signer=SecOCSender(key) if key else None)
    status = 0
    cpu = CpuMeter()
    try:
        if args.mode == "lockstep":
            node.run_lockstep(args.preroll, pace=args.pace)
        else:
            node.run_realtime(wait_ecu_s=args.wait_ecu)
    except NodeError as exc:
        print(f"plant: error: {exc}", file=sys.stderr)
        status = 3
    except (StopRequestedError, KeyboardInterrupt):
        status = 0 if runner.done else 1
    finally:
        if args.trace and not watch.orphaned:
            with open(args.trace, "wb") as fh:  # a file object: np.savez adds ".npz" to names
                np.savez(fh, **runner.arrays())  # type: ignore[arg-type]
        if args.stats and not watch.orphaned:
            stats = node.report() | cpu.as_dict()
            with open(args.stats, "w", encoding="utf-8") as fh:
                json.dump(stats, fh)
        bus.shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
