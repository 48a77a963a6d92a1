"""``hil``: the command line of the rig.

    hil model --gear N [--json]                     the design model's numbers
    hil busload [--json]                            worst-case CAN bus load of the DBC
    hil run SCENARIO [--no-control] [--mil|--lockstep|--realtime] [-i I -c C] [--gear N]
            [--param NAME=VALUE ...] [--log FILE] [--out DIR] [--json]
    hil sweep SCENARIO --param NAME=V1,V2,... [--param NAME=V] [--jobs N] [--json]
    hil paper --out DIR [--bus] [--jobs N]
    hil decode LOG [--csv OUT] [--json]
    hil plot LOG|RUN_DIR [--out PNG]
    hil bus [--host H] [--port P]
    hil plant ... / hil ecu ...                      the nodes (python -m plant / python -m ecu)
    hil calibrate [--param NAME=VALUE ...] [--out FILE]

Every error is one line on stderr naming the input and what was expected, exit status 2.
scipy.signal (the design model), matplotlib (plots) and the paper and fault reports are
imported by the commands that use them: at the top they cost every command 1.2 s to start.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dbc.busload import bus_load
from dbc.network import load_network
from hil.decode import decode_log, write_csv
from hil.errors import HilError, UsageError
from hil.faults import parse_fault
from hil.kpi import trace_kpis
from hil.mil import run
from hil.params import build_calibration, describe_params, parse_params, scenario_with
from hil.rig import run_rig
from hil.spec import BusSpec, RunSpec
from hil.sweep import Case, expand_sweep, run_cases
from plant.params import default_params
from plant.scenario import scenario_names

__all__ = ["main"]

def _print_table(title: str, rows: dict[str, Any]) -> None:
    print(title)
    width = max(len(k) for k in rows)
    for key, val in rows.items():
        if isinstance(val, float):
            text = f"{val:.6g}"
        elif val is None:
            text = "-"
        else:
            text = str(val)
        print(f"  {key:<{width}}  {text}")


def _cmd_model(args: argparse.Namespace) -> int:
    try:
        from plant.design_model import design_model  # scipy.signal: 0.75 s to import

        dm = design_model(default_params(), args.gear)
    except ValueError as exc:
        raise UsageError(f"--gear: {exc}") from None
    d = dm.as_dict()
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    rows = {k: v for k, v in d.items() if not isinstance(v, dict)}
    rows["y/Tf"] = _fmt_tf(d["tf_engine"])
    rows["y/Tt"] = _fmt_tf(d["tf_load"])
    _print_table(f"design model, gear {dm.gear} (y = wheel acceleration, rad/s^2)", rows)
    return 0


def _fmt_tf(tf: Any) -> str:
    def poly(c: list[float]) -> str:
        deg = len(c) - 1
        return " + ".join(f"{x:.6g}" + (f" s^{deg - i}" if deg - i > 1 else " s" if deg - i == 1
                                        else "") for i, x in enumerate(c))
    return f"({poly(tf['num'])}) / ({poly(tf['den'])})"


def _run_spec(args: argparse.Namespace, out_dir: Path | None) -> RunSpec:
    """The one description of the run the command line asks for."""
    scen_over, model_over, ecu_over = parse_params(args.param or [])
    if args.gear is not None:
        scen_over["gear"] = args.gear
    mode = args.mode or ("mil" if args.no_control else "realtime")
    if mode == "mil" and (args.interface or args.channel or args.log):
        raise UsageError("--interface/--channel/--log: expected --lockstep or --realtime "
                         "(--mil has no bus)")
    if args.interface == "hil" and not args.channel:
        raise UsageError("-i hil: expected -c HOST:PORT, the relay's address (hil bus "
                         "prints it); or leave -i out and the rig starts its own")
    faults = tuple(args.fault or [])
    for f in faults:
        parse_fault(f)  # a bad spec is refused before anything starts
    logs = list(args.log or [])
    if out_dir is not None and mode != "mil":
        logs += [str(out_dir / f"run.{ext}") for ext in ("blf", "asc", "log")]
    return RunSpec(scenario=scenario_with(args.scenario, scen_over),
                   calibration=None if args.no_control else
                   build_calibration(ecu_over, args.calibration),
                   mode=mode, model_options=model_over,
                   bus=BusSpec(args.interface, args.channel), faults=faults,
                   logs=tuple(logs), restart_ecu=args.restart_ecu,
                   keep_awake=not args.no_keep_awake)


def _cmd_run(args: argparse.Namespace) -> int:
    out_dir = Path(args.out) if args.out else None
    spec = _run_spec(args, out_dir)
    scenario, cal, mode = spec.scenario, spec.calibration, spec.mode
    model_over: dict[str, Any] = dict(spec.model_options)
    if out_dir is not None:
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"--out {out_dir}: {exc.strerror}") from None
    rig = None
    if mode == "mil":
        try:
            trace = run(scenario, cal, progress=_progress_for(args), **model_over)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        _end_progress()
    else:
        if not args.json:
            print(f"hil: {mode} run of {scenario.name} ({scenario.duration_s:g} s simulated) on "
                  f"{args.interface or 'the loopback broker'} ...", file=sys.stderr, flush=True)
        rig = run_rig(spec, progress=_progress_for(args),
                      on_started=lambda pids: print(
                          "hil: started " + ", ".join(f"{k} pid {v}" for k, v in pids.items()),
                          file=sys.stderr, flush=True))
        _end_progress()
        trace = rig.trace
    kpis = trace_kpis(trace)
    result: dict[str, Any] = {"scenario": scenario.name, "gear": scenario.gear,
                              "control": cal is not None, "mode": mode, **kpis}
    if rig is not None:
        result["bus"] = rig.bus_figures()
    if out_dir is not None:
        try:
            _write_run_dir(out_dir, trace, result, scenario, model_over, rig)
        except OSError as exc:
            raise UsageError(f"--out {out_dir}: cannot write {exc.filename or 'it'} "
                             f"({exc.strerror})") from None
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        what = "no control" if cal is None else (
            f"ECU {cal.task_period_us / 1000:g} ms, "
            f"{'paper gain programs' if cal.schedule else 'constant gain'}")
        _print_table(f"{scenario.title} (gear {scenario.gear}, {what}, {mode})", kpis)
        if rig is not None:
            _print_bus(rig)
        if out_dir is not None:
            what = "logs, decoded.csv, " if rig is not None else ""
            print(f"  wrote {out_dir}/ ({what}trace.npz, kpis.json, plot.png)")
    return 0


_PROGRESS_SHOWN = [False]  # a progress line is open on stderr: end it before anything else


def _progress_line() -> Callable[[float, float], None]:
    """A printer of ``sim 2.3 / 5 s`` on stderr, at most every 0.5 simulated seconds."""
    last = -1.0

    def show(sim_s: float, total_s: float) -> None:
        nonlocal last
        if sim_s - last >= 0.5:
            last = sim_s
            _PROGRESS_SHOWN[0] = True
            print(f"\r  sim {sim_s:4.1f} / {total_s:g} s", end="", file=sys.stderr, flush=True)

    return show


def _progress_for(args: argparse.Namespace) -> Callable[[float, float], None] | None:
    """Progress on stderr in every mode; with --json only on a terminal (stdout stays JSON
    in both cases, and a captured stderr stays free of progress lines)."""
    return _progress_line() if not args.json or sys.stderr.isatty() else None


def _end_progress() -> None:
    if _PROGRESS_SHOWN[0]:
        _PROGRESS_SHOWN[0] = False
        print(file=sys.stderr, flush=True)


def _write_run_dir(out_dir: Path, trace: Any, result: dict[str, Any], scenario: Any,
                   model_over: dict[str, Any], rig: Any) -> None:
    np.savez(out_dir / "trace.npz", **trace.series)  # type: ignore[arg-type]
    np.savez(out_dir / "open_loop.npz",
             **run(scenario, None, **model_over).series)  # type: ignore[arg-type]
    (out_dir / "kpis.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    if rig is not None:
        write_csv(decode_log(out_dir / "run.blf"), out_dir / "decoded.csv")
    from hil.plot import plot_run_dir  # matplotlib: only when a plot is asked for

    plot_run_dir(out_dir)


def _print_bus(rig: Any) -> None:
    fig = rig.bus_figures()
    print(f"bus: {fig['interface']}, {fig['mode']}, {fig['wall_s']:.2f} s wall "
          f"({fig['realtime_factor']:.1f}x real time)")
    for name, n in sorted(fig["frames"].items()):
        print(f"  {name:<17} {n:6d} frames")
    errors = {k: n for k, n in rig.error_counts().items() if n}
    print("  errors: " + (", ".join(f"{k} {n}" for k, n in errors.items()) if errors
                          else "none (every E2E, SecOC, timeout and safe-default counter 0)"))
    print(f"  ECU overruns {fig['ecu'].get('overruns', 0)}, plant steps > 2 ms late "
          f"{fig['plant'].get('overruns', 0)} (latest "
          f"{fig['plant'].get('max_lateness_ms', 0.0):.1f} ms)")
    age = fig["ecu"].get("sample_age_ms") or {}
    if age.get("p50") is not None:
        print(f"  ECU sampling delay (engine frame age at a step) p50 {age['p50']:.3f} ms, "
              f"p99 {age['p99']:.3f} ms, max {age['max']:.3f} ms")
    jit = fig["ecu"].get("jitter_ms") or {}
    if jit.get("p50") is not None:
        print(f"  ECU jitter p50 {jit['p50']:.3f} ms, p99 {jit['p99']:.3f} ms, "
              f"max {jit['max']:.3f} ms")
    cpu = {name: fig[name]["cpu_pct"] for name in ("plant", "ecu", "broker")
           if "cpu_pct" in fig.get(name, {})}
    if cpu:
        print("  CPU " + ", ".join(f"{name} {pct:.0f} %" for name, pct in cpu.items()) +
              " of one core")


def _cmd_decode(args: argparse.Namespace) -> int:
    dec = decode_log(args.log)
    if args.csv:
        write_csv(dec, args.csv)
    stats = {name: vars(st) for name, st in dec.stats.items()}
    if args.json:
        print(json.dumps({"duration_s": dec.duration_s, "time_base": dec.time_base,
                          "bus_load_pct": dec.bus_load_pct, "unknown_frames": dec.unknown_frames,
                          "messages": stats}, indent=2))
        return 0
    print(f"{args.log}: {len(dec.rows)} frames, {dec.duration_s:.2f} s, measured bus load "
          f"{dec.bus_load_pct:.1f} %, cycle times in {dec.time_base} time")
    print(f"  {'message':<17} {'count':>6} {'cycle ms':>9} {'jitter ms':>9} {'DBC ms':>7} "
          f"{'late':>5} {'early':>5} {'E2E err':>7}")
    for name, st in stats.items():
        cyc = "-" if st["cycle_ms"] is None else f"{st['cycle_ms']:.2f}"
        jit = "-" if st["jitter_ms"] is None else f"{st['jitter_ms']:.3f}"
        print(f"  {name:<17} {st['count']:>6} {cyc:>9} {jit:>9} {st['dbc_cycle_ms']:>7.0f} "
              f"{st['violations']:>5} {st['early']:>5} {st['e2e_errors']:>7}")
    if args.csv:
        print(f"  wrote {args.csv}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    path = Path(args.source)
    if args.out and Path(args.out).suffix.lower() not in (".png", ".svg", ".pdf"):
        raise UsageError(f"--out {args.out}: expected a .png, .svg or .pdf file")
    from hil.plot import plot_log, plot_run_dir

    try:
        target = plot_run_dir(path, args.out) if path.is_dir() else plot_log(path, args.out)
    except OSError as exc:
        raise UsageError(f"--out {exc.filename or args.out}: {exc.strerror}") from None
    print(f"wrote {target}")
    return 0


def _cmd_bus(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port {args.port}: expected 0 (a free port) to 65535")
    if not _is_loopback(args.host):
        if not args.allow_remote:
            raise UsageError(f"--host {args.host}: expected a loopback address (127.0.0.1, "
                             "::1); add --allow-remote to serve other machines")
        print(f"hil bus: warning: listening on {args.host}: any machine that reaches it can "
              "send frames on this bus", file=sys.stderr, flush=True)

    def ready(port: int) -> None:
        how = (f"-i remote -c ws://{args.host}:{port}/ (trace page "
               f"http://{args.host}:{port}/)" if args.remote else f"-i hil -c {args.host}:{port}")
        print(f"hil bus: listening; attach with  {how}  (Ctrl-C stops)", file=sys.stderr,
              flush=True)

    try:
        if args.remote:
            from hil.broker import serve
            serve(args.host, args.port, ready=ready)
        else:
            from hil.tcpbus import serve as relay_serve
            relay_serve(args.host, args.port, ready=ready)
    except KeyboardInterrupt:  # Ctrl-C, SIGTERM or SIGHUP at any point: how a bus is stopped
        return 0
    except OSError as exc:
        raise UsageError(f"hil bus: cannot bind {args.host}:{args.port} "
                         f"({exc.strerror})") from None
    return 0


def _is_loopback(host: str) -> bool:
    import ipaddress

    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _cmd_node(args: argparse.Namespace) -> int:
    if args.command == "plant":
        from plant.__main__ import main as node_main
    else:
        from ecu.__main__ import main as node_main
    return int(node_main(args.rest))


def _cmd_sweep(args: argparse.Namespace) -> int:
    name, values, fixed = expand_sweep(args.param or [])
    cases = [Case(args.scenario, (f"{name}={v}", *fixed), not args.no_control,
                  label=f"{name}={v}") for v in values]
    results = run_cases(cases, args.jobs)
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    cols = ("overshoot_pct", "shunt_pct", "t_shunt_s", "settling_s", "slip_area_rad",
            "slip_energy_j", "relock_s")
    print(f"{args.scenario}: {name} swept" + (f" ({', '.join(fixed)})" if fixed else ""))
    print("  " + f"{name:>12} " + " ".join(f"{c:>14}" for c in cols))
    for v, res in zip(values, results, strict=True):
        print("  " + f"{v:>12} " + " ".join(
            f"{'-' if res[c] is None else f'{res[c]:.4g}':>14}" for c in cols))
    return 0


def _cmd_paper(args: argparse.Namespace) -> int:
    from hil.paper import write_paper

    summary = write_paper(args.out, bus=args.bus, jobs=args.jobs)
    print(f"wrote {args.out}/README.md and figures ({summary['wall_s']:.1f} s)")
    return 0


def _cmd_faults(args: argparse.Namespace) -> int:
    from hil.fault_report import run_catalogue

    rows = run_catalogue(args.out)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'fault':<26} {'unsafe':>6} {'max dev m/s2':>12} {'lost':>5} {'rejected':>8} "
          f"{'recovered':>9}")
    for r in rows:
        print(f"{r['fault']:<26} {r['unsafe_commands']:>6} "
              f"{r['max_accel_deviation_m_s2']:>12.3f} {r['frames_lost']:>5} "
              f"{r['frames_rejected']:>8} {str(r['recovered']):>9}")
    if args.out:
        print(f"wrote {args.out}/README.md, faults.json and a log per fault")
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    _, _, ecu_over = parse_params(args.param or [])
    cal = build_calibration(ecu_over)
    if args.out:
        try:
            cal.save(args.out)
        except OSError as exc:
            raise UsageError(f"--out {args.out}: {exc.strerror}") from None
    else:
        print(cal.to_json())
    return 0


def _cmd_busload(args: argparse.Namespace) -> int:
    net = load_network()
    load = bus_load(net)
    if args.json:
        print(json.dumps({"bitrate_bit_s": load.bitrate_bit_s, "total_pct": 100 * load.total,
                          "per_message_pct": {k: 100 * v for k, v in load.per_message.items()}},
                         indent=2))
        return 0
    print(f"worst-case bus load at {load.bitrate_bit_s // 1000} kbit/s "
          f"(bit stuffing worst case, {net.path.name})")
    for name, frac in load.per_message.items():
        spec = net.spec(name)
        print(f"  0x{spec.frame_id:03X} {name:<17} {spec.length} B every "
              f"{spec.cycle_s * 1e3:5.0f} ms  {100 * frac:5.2f} %")
    print(f"  total{'':<37}{100 * load.total:5.2f} %")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hil", description="Anti-shuffle clutch ECU rig.")
    parser.add_argument("--version", action="version",
                        version=f"%(prog)s {importlib.metadata.version('antishuffle-hil')}")
    sub = parser.add_subparsers(dest="command", required=True)

    p_model = sub.add_parser("model", help="design-model transfer functions for a gear")
    p_model.add_argument("--gear", type=int, default=1, help="gear 1-3 (default 1)")
    p_model.add_argument("--json", action="store_true", help="print JSON")
    p_model.set_defaults(func=_cmd_model)

    p_bus = sub.add_parser("busload", help="worst-case bus load of the DBC's cycle times")
    p_bus.add_argument("--json", action="store_true", help="print JSON")
    p_bus.set_defaults(func=_cmd_busload)

    p_run = sub.add_parser(
        "run", help="run a scenario and print its KPIs",
        description="Run a scenario and print its KPIs. Default mode: --realtime on the "
                    "loopback broker (plant and ECU as processes); --mil with --no-control.",
        epilog="--param names, units and ranges: " + describe_params())
    p_run.add_argument("scenario", help=f"one of {', '.join(scenario_names())} or a .toml path")
    p_run.add_argument("--no-control", action="store_true", help="clutch fully clamped")
    mode = p_run.add_mutually_exclusive_group()
    mode.add_argument("--mil", dest="mode", action="store_const", const="mil",
                      help="plant and ECU in one process, no bus (default with --no-control)")
    mode.add_argument("--lockstep", dest="mode", action="store_const", const="lockstep",
                      help="plant and ECU on the bus, one ECU period per harness sync: "
                           "deterministic, as fast as the machine allows")
    mode.add_argument("--realtime", dest="mode", action="store_const", const="realtime",
                      help="plant and ECU on the bus against the wall clock (the default)")
    p_run.add_argument("--gear", type=int, help="override the scenario's gear (1-3)")
    p_run.add_argument("--param", action="append", metavar="NAME=VALUE",
                       help="override a scenario or model parameter (repeatable)")
    p_run.add_argument("-i", "--interface", help="python-can interface (default: the "
                       "loopback broker, nodes as processes; 'virtual': threads)")
    p_run.add_argument("-c", "--channel", help="python-can channel")
    p_run.add_argument("--log", action="append", metavar="FILE",
                       help="also log the bus here (.blf, .asc, .log, .csv, .mf4; repeatable)")
    p_run.add_argument("--out", metavar="DIR", help="write logs, CSV, KPI JSON and a plot")
    p_run.add_argument("--calibration", metavar="FILE", help="ECU calibration JSON file")
    p_run.add_argument("--restart-ecu", action="store_true",
                       help="restart the ECU process once if it dies (real time, processes)")
    p_run.add_argument("--no-keep-awake", action="store_true",
                       help="real time: let idle CPUs halt (by default a lowest-priority loop "
                            "per CPU keeps them awake: fewer missed periods on VMs)")
    p_run.add_argument("--fault", action="append", metavar="SPEC",
                       help="inject MESSAGE:KIND[:SIGNAL=RAW][@T1-T2][~P] (lock-step, virtual)")
    p_run.add_argument("--json", action="store_true", help="print JSON")
    p_run.set_defaults(func=_cmd_run, mode=None)

    p_sw = sub.add_parser("sweep", help="KPIs of a scenario over values of one parameter")
    p_sw.add_argument("scenario")
    p_sw.add_argument("--param", action="append", metavar="NAME=V1,V2,...",
                      help="the swept parameter (one), and fixed NAME=VALUE ones")
    p_sw.add_argument("--no-control", action="store_true")
    p_sw.add_argument("--jobs", type=int, help="worker processes (default: every core)")
    p_sw.add_argument("--json", action="store_true")
    p_sw.set_defaults(func=_cmd_sweep)

    p_pa = sub.add_parser("paper", help="reproduce the paper: report and figures")
    p_pa.add_argument("--out", required=True, metavar="DIR")
    p_pa.add_argument("--bus", action="store_true", help="controlled runs over the lock-step rig")
    p_pa.add_argument("--jobs", type=int)
    p_pa.set_defaults(func=_cmd_paper)

    p_f = sub.add_parser("faults", help="run the fault catalogue on S1")
    p_f.add_argument("--out", metavar="DIR")
    p_f.add_argument("--json", action="store_true")
    p_f.set_defaults(func=_cmd_faults)

    p_dec = sub.add_parser("decode", help="decode a CAN log with the DBC, with statistics")
    p_dec.add_argument("log")
    p_dec.add_argument("--csv", metavar="OUT", help="write the physical signals as CSV")
    p_dec.add_argument("--json", action="store_true", help="print the statistics as JSON")
    p_dec.set_defaults(func=_cmd_decode)

    p_plot = sub.add_parser("plot", help="PNG of a run directory or a log")
    p_plot.add_argument("source", metavar="LOG|RUN_DIR")
    p_plot.add_argument("--out", metavar="PNG")
    p_plot.set_defaults(func=_cmd_plot)

    p_b = sub.add_parser("bus", help="start the loopback CAN broker standalone")
    p_b.add_argument("--host", default="127.0.0.1",
                     help="address to listen on (default 127.0.0.1; anything but loopback "
                          "needs --allow-remote)")
    p_b.add_argument("--port", type=int, default=0,
                     help="TCP port 0-65535 (default 0: a free one, printed)")
    p_b.add_argument("--allow-remote", action="store_true",
                     help="allow a non-loopback --host (prints a warning)")
    p_b.add_argument("--remote", action="store_true",
                     help="python-can-remote's websocket broker instead of the frame relay")
    p_b.set_defaults(func=_cmd_bus)

    for node in ("plant", "ecu"):
        p_n = sub.add_parser(node, help=f"run the {node} node (python -m {node} --help)",
                             add_help=False)
        p_n.add_argument("rest", nargs=argparse.REMAINDER)
        p_n.set_defaults(func=_cmd_node)

    p_cal = sub.add_parser("calibrate", help="print or save the ECU calibration")
    p_cal.add_argument("--param", action="append", metavar="NAME=VALUE",
                       help="gain, schedule, gain_form, task_period_ms")
    p_cal.add_argument("--out", metavar="FILE", help="write JSON here instead of printing")
    p_cal.set_defaults(func=_cmd_calibrate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list and args_list[0] in ("plant", "ecu"):  # the nodes parse their own options
        return _cmd_node(argparse.Namespace(command=args_list[0], rest=args_list[1:]))
    parser = build_parser()
    args = parser.parse_args(args_list)
    for sig in (signal.SIGTERM, signal.SIGHUP):  # stop as Ctrl-C does: every child, every file
        signal.signal(sig, _interrupt)
    try:
        return int(args.func(args))
    except HilError as exc:
        _end_progress()
        print(f"hil: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        _end_progress()
        print("hil: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `hil ... | head`: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no 2nd error at exit
        return 0


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
