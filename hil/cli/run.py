"""``hil run SCENARIO [--mil|--lockstep|--realtime] ...``: one run, its KPIs, and with
``--out`` a folder of logs, decoded CSV, trace, KPI JSON and a plot."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from hil.analysis.kpi import trace_kpis
from hil.analysis.mdf import MDF_MISSING, mdf_available, require_mdf
from hil.cli import ecu_core
from hil.cli.output import end_progress, print_table, progress_for
from hil.errors import UsageError
from hil.params import build_calibration, describe_params, parse_params, scenario_with
from hil.rig import RunResult, run
from hil.rig.faults import parse_fault
from hil.rig.rundir import write_run_dir
from hil.spec import BusSpec, RunSpec
from plant.scenario import scenario_names


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "run", help="run a scenario and print its KPIs",
        description="Run a scenario and print its KPIs. Default mode: --realtime on the "
                    "loopback broker (plant and ECU as processes); --mil with --no-control.",
        epilog="--param names, units and ranges: " + describe_params())
    p.add_argument("scenario", help=f"one of {', '.join(scenario_names())} or a .toml path")
    p.add_argument("--no-control", action="store_true", help="clutch fully clamped")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--mil", dest="mode", action="store_const", const="mil",
                      help="plant and ECU in one process, no bus (default with --no-control)")
    mode.add_argument("--lockstep", dest="mode", action="store_const", const="lockstep",
                      help="plant and ECU on the bus, one ECU period per harness sync: "
                           "deterministic, as fast as the machine allows")
    mode.add_argument("--realtime", dest="mode", action="store_const", const="realtime",
                      help="plant and ECU on the bus against the wall clock (the default)")
    p.add_argument("--gear", type=int, help="override the scenario's gear (1-3)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="override a scenario or model parameter (repeatable)")
    p.add_argument("-i", "--interface", help="python-can interface (default: the "
                   "loopback broker, nodes as processes; 'virtual': threads)")
    p.add_argument("-c", "--channel", help="python-can channel")
    p.add_argument("--log", action="append", metavar="FILE",
                   help="also log the bus here (.blf, .asc, .log, .csv, .mf4; repeatable)")
    p.add_argument("--out", metavar="DIR", help="write logs, CSV, KPI JSON and a plot")
    p.add_argument("--calibration", metavar="FILE", help="ECU calibration JSON file")
    p.add_argument("--restart-ecu", action="store_true",
                   help="restart the ECU process once if it dies (real time, processes)")
    p.add_argument("--no-keep-awake", action="store_true",
                   help="real time: let idle CPUs halt (by default a lowest-priority loop "
                        "per CPU keeps them awake: fewer missed periods on VMs)")
    p.add_argument("--fault", action="append", metavar="SPEC",
                   help="inject MESSAGE:KIND[:SIGNAL=RAW][@T1-T2][~P] (lock-step, virtual)")
    p.add_argument("--no-xcp", action="store_true",
                   help="no XCP slave in the ECU (by default it runs, over processes)")
    p.add_argument("--xcp-key", metavar="FILE",
                   help="unlock the ECU's XCP calibration and DAQ with keys derived from this "
                        "key file (created, readable by you only, if it does not exist); "
                        "without it they stay locked to everyone")
    p.add_argument("--live", action="store_true",
                   help="watch the run in a browser: a live view on 127.0.0.1 (URL on stderr)")
    p.add_argument("--live-port", type=int, default=0, metavar="PORT",
                   help="the live view's port (default 0: a free one)")
    p.add_argument("--pace", type=float, default=0.0, metavar="X",
                   help="lock-step over processes: at most X times real time (1.0 for a live "
                        "view to follow; default 0: flat out)")
    p.add_argument("--json", action="store_true", help="print JSON")
    ecu_core.add_argument(p)
    p.set_defaults(func=main, mode=None)


def run_spec(args: argparse.Namespace, out_dir: Path | None) -> RunSpec:
    """The one description of the run the command line asks for."""
    scen_over, model_over, ecu_over = parse_params(args.param or [])
    if args.gear is not None:
        scen_over["gear"] = args.gear
    mode = args.mode or ("mil" if args.no_control else "realtime")
    if mode == "mil" and (args.interface or args.channel or args.log):
        raise UsageError("--interface/--channel/--log: expected --lockstep or --realtime "
                         "(--mil has no bus)")
    if args.interface == "relay" and not args.channel:
        raise UsageError("-i relay: expected -c HOST:PORT, the relay's address (hil bus "
                         "prints it); or leave -i out and the rig starts its own")
    if args.live and (mode == "mil" or args.interface == "virtual"):
        raise UsageError("--live: expected a bus another process can attach to (--lockstep "
                         "or --realtime, without -i virtual: python-can's virtual bus stays "
                         "in one process)")
    if not 0 <= args.live_port <= 65535:
        raise UsageError(f"--live-port {args.live_port}: expected 0 (a free port) to 65535")
    if args.pace and (mode != "lockstep" or args.interface == "virtual" or args.pace < 0):
        raise UsageError(f"--pace {args.pace:g}: expected a positive factor with --lockstep "
                         "over processes (not -i virtual)")
    faults = tuple(args.fault or [])
    for f in faults:
        parse_fault(f)  # a bad spec is refused before anything starts
    logs = list(args.log or [])
    for log in logs:
        if log.lower().endswith(".mf4"):
            require_mdf(f"--log {log}")  # refused before anything starts
    if out_dir is not None and mode != "mil":
        logs += [str(out_dir / f"run.{ext}") for ext in ("blf", "asc", "log")]
        if mdf_available():
            logs.append(str(out_dir / "run.mf4"))
        else:
            print(f"hil: {out_dir / 'run.mf4'} not written: {MDF_MISSING}", file=sys.stderr)
    return RunSpec(scenario=scenario_with(args.scenario, scen_over),
                   calibration=None if args.no_control else
                   build_calibration(ecu_over, args.calibration),
                   mode=mode, model_options=model_over,
                   bus=BusSpec(args.interface, args.channel), faults=faults,
                   logs=tuple(logs), restart_ecu=args.restart_ecu,
                   keep_awake=not args.no_keep_awake, xcp=not args.no_xcp,
                   xcp_key=_xcp_key(args), live_port=args.live_port if args.live else None,
                   pace=args.pace)


def _xcp_key(args: argparse.Namespace) -> str | None:
    """The XCP key file (a new one if it is not there yet), or None."""
    if args.xcp_key is None:
        return None
    if args.no_xcp:
        raise UsageError("--xcp-key with --no-xcp: expected one of them")
    from dbc.secoc import SecOCError, SecOCKey

    path = Path(args.xcp_key)
    try:
        if path.exists():
            SecOCKey.load(path)
        else:
            SecOCKey.generate(path)
            print(f"hil: XCP key written to {path} (a master derives its unlock keys from "
                  f"it: ecu.xcp.xcp_secret)", file=sys.stderr)
    except SecOCError as exc:
        raise UsageError(f"--xcp-key {path}: {exc}") from None
    return str(path.resolve())


def main(args: argparse.Namespace) -> int:
    out_dir = Path(args.out) if args.out else None
    spec = run_spec(args, out_dir)
    if out_dir is not None:
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"--out {out_dir}: {exc.strerror}") from None
    if spec.mode != "mil" and not args.json:
        print(f"hil: {spec.mode} run of {spec.scenario.name} ({spec.scenario.duration_s:g} s "
              f"simulated) on {args.interface or 'the loopback broker'} ...", file=sys.stderr,
              flush=True)
    res = run(spec, progress=progress_for(args), on_started=_print_started)
    end_progress()
    kpis = trace_kpis(res.trace)
    result: dict[str, Any] = {"scenario": spec.scenario.name, "gear": spec.scenario.gear,
                              "control": spec.calibration is not None, "mode": spec.mode,
                              "plant": res.plant_backend, "ecu_core": res.ecu_core or None,
                              **kpis}
    if res.on_bus:
        result["bus"] = res.bus_figures()
    if out_dir is not None:
        try:
            write_run_dir(out_dir, spec, res, result)
        except OSError as exc:
            raise UsageError(f"--out {out_dir}: cannot write {exc.filename or 'it'} "
                             f"({exc.strerror})") from None
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    cal = spec.calibration
    what = "no control" if cal is None else (
        f"ECU {cal.task_period_us / 1000:g} ms, "
        f"{'paper gain programs' if cal.schedule else 'constant gain'}")
    print_table(f"{spec.scenario.title} (gear {spec.scenario.gear}, {what}, {spec.mode})", kpis)
    core = f"; ECU core: {res.ecu_core}" if res.ecu_core else ""
    print(f"plant: {res.plant_backend}{core}; {res.wall_s:.2f} s wall "
          f"({spec.scenario.duration_s / res.wall_s:.0f}x real time)")
    if res.on_bus:
        _print_bus(res)
    if out_dir is not None:
        what = ("logs, decoded.csv, " if res.on_bus else "") + (
            "run.mf4, " if (out_dir / "run.mf4").exists() else "")
        print(f"  wrote {out_dir}/ ({what}trace.npz, kpis.json, plot.png, report.html)")
    return 0


def _print_started(pids: dict[str, int]) -> None:
    print("hil: started " + ", ".join(f"{k} pid {v}" for k, v in pids.items()),
          file=sys.stderr, flush=True)


def _print_bus(res: RunResult) -> None:
    fig = res.bus_figures()
    print(f"bus: {fig['interface']}, {fig['mode']}, {fig['wall_s']:.2f} s wall "
          f"({fig['realtime_factor']:.1f}x real time)")
    for name, n in sorted(fig["frames"].items()):
        print(f"  {name:<17} {n:6d} frames")
    errors = {k: n for k, n in res.error_counts().items() if n}
    print("  errors: " + (", ".join(f"{k} {n}" for k, n in errors.items()) if errors
                          else "none (every E2E, SecOC, timeout and safe-default counter 0)"))
    print(f"  ECU overruns {fig['ecu'].get('overruns', 0)}, plant steps > 2 ms late "
          f"{fig['plant'].get('overruns', 0)} (latest "
          f"{fig['plant'].get('max_lateness_ms', 0.0):.1f} ms)")
    for key, what in (("sample_age_ms", "ECU sampling delay (engine frame age at a step)"),
                      ("jitter_ms", "ECU jitter")):
        q = fig["ecu"].get(key) or {}
        if q.get("p50") is not None:
            print(f"  {what} p50 {q['p50']:.3f} ms, p99 {q['p99']:.3f} ms, "
                  f"max {q['max']:.3f} ms")
    cpu = {name: fig[name]["cpu_pct"] for name in ("plant", "ecu", "broker")
           if "cpu_pct" in fig.get(name, {})}
    if cpu:
        print("  CPU " + ", ".join(f"{name} {pct:.0f} %" for name, pct in cpu.items()) +
              " of one core")
