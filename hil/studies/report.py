"""``hil report``: the measured pages of the docs, written from a fresh run.

Every table of numbers in ``docs/`` comes from here (or from ``hil paper`` and ``hil faults``,
which ``make docs`` runs beside it), headed by the date, the command and the machine, so a
reader can tell what was measured where and rerun it. Nothing is copied by hand.

Pages: ``plant.md`` (open loop per gear, the design model), ``closed-loop.md`` (the ECU on
every scenario, in process, and lock-step's equality with it), ``bus.md`` (the DBC's frames
and bus load, worst case and measured), ``rig.md`` (a real-time run over processes against
lock-step, every counter), ``performance.md`` (step costs and speeds), ``tour.md`` (one run,
its plot and its decoded log).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dbc.busload import bus_load
from dbc.network import load_network
from ecu.calibration import Calibration
from hil.analysis.decode import decode_log
from hil.analysis.kpi import trace_kpis
from hil.errors import HilError
from hil.params import build_calibration, parse_params, scenario_with
from hil.rig import run
from hil.spec import BusSpec, RunSpec
from hil.studies.provenance import header as _header
from plant.design_model import design_model
from plant.params import default_params

__all__ = ["PAGES", "write_report"]


def _f(x: Any, nd: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.{nd}g}" if abs(x) < 1e4 else f"{x:.0f}"
    return str(x)


def _cal(*params: str) -> Calibration:
    return build_calibration(parse_params(params)[2])


def _plant_page() -> list[str]:
    lines = _header("The plant, measured", "hil report")
    lines += ["Open-loop tip-in (`hil run tip-in --no-control --mil --gear N`) against the "
              "design model's damped frequency (`hil model --gear N`):", "",
              "| gear | overshoot % | first peak s | shuffle Hz (full model) | "
              "design model Hz | settling s |", "|---|---|---|---|---|---|"]
    for gear in (1, 2, 3):
        k = trace_kpis(run(RunSpec(scenario_with("tip-in", {"gear": gear}), None,
                                   mode="mil")).trace)
        lines.append(f"| {gear} | {_f(k['overshoot_pct'])} | {_f(k['t_peak_s'])} | "
                     f"{_f(k['oscillation_hz'])} | "
                     f"{design_model(default_params(), gear).damped_frequency_hz:.3g} | "
                     f"{_f(k['settling_s'])} |")
    lines += ["", "| scenario, no control | overshoot % | settling s |", "|---|---|---|"]
    for name in ("tip-in-backlash", "tip-out"):
        k = trace_kpis(run(RunSpec(scenario_with(name, {}), None, mode="mil")).trace)
        lines.append(f"| {name} | {_f(k['overshoot_pct'])} | {_f(k['settling_s'])} |")
    from hil.studies.paper import design_model_section

    return lines + [""] + design_model_section()


#: the closed-loop table's rows: label, scenario, calibration --param values
CLOSED_LOOP_CASES = (
    ("S1 tip-in, no control", "tip-in", None),
    ("S1, K = 250", "tip-in", ("schedule=constant",)),
    ("S1, Eq. 35, gain after (default)", "tip-in", ()),
    ("S1, Eq. 35, gain inside", "tip-in", ("gain_form=inside",)),
    ("S2 backlash, no control", "tip-in-backlash", None),
    ("S2, K = 150", "tip-in-backlash", ("schedule=constant",)),
    ("S2, Eq. 36, gain after (default)", "tip-in-backlash", ()),
    ("S3 tip-out, no control", "tip-out", None),
    ("S3, K = 20", "tip-out", ("schedule=constant",)),
)


def _closed_loop_page() -> list[str]:
    lines = _header("The ECU in the loop, measured", "hil report")
    lines += ["In process (`hil run SCENARIO --mil [--param ...]`); the lock-step rig gives "
              "the same numbers (below).", "",
              "| case | overshoot % | first peak % | settling s | slip area rad | friction J | "
              "relock s | peak jerk m/s^3 |", "|---|---|---|---|---|---|---|---|"]
    for label, scenario, params in CLOSED_LOOP_CASES:
        cal = None if params is None else _cal(*params)
        k = trace_kpis(run(RunSpec(scenario_with(scenario, {}), cal, mode="mil")).trace)
        lines.append(f"| {label} | {_f(k['overshoot_pct'])} | {_f(k['shunt_pct'])} | "
                     f"{_f(k['settling_s'])} | {_f(k['slip_area_rad'])} | "
                     f"{_f(k['slip_energy_j'])} | {_f(k['relock_s'])} | "
                     f"{_f(k['peak_jerk_m_s3'])} |")
    lines += ["", "Lock-step over python-can `virtual` against in process, default "
              "calibration:", "", "| scenario | periods | identical clamp requests | "
              "identical acceleration trace |", "|---|---|---|---|"]
    for scenario in ("tip-in", "tip-in-backlash", "tip-out"):
        spec = RunSpec(scenario_with(scenario, {}), _cal(), mode="mil")
        mil = run(spec).trace
        rig = run(RunSpec(spec.scenario, spec.calibration, mode="lockstep",
                          bus=BusSpec("virtual")))
        same_req = np.array_equal(mil["clamp_cmd_n"], rig.trace["clamp_cmd_n"])
        same_a = np.array_equal(mil["accel_m_s2"], rig.trace["accel_m_s2"])
        lines.append(f"| {scenario} | {rig.ecu.get('steps', 0)} | {'yes' if same_req else 'NO'}"
                     f" | {'yes' if same_a else 'NO'} |")
    return lines


def _bus_page() -> list[str]:
    net = load_network()
    load = bus_load(net)
    lines = _header("The bus, from the DBC and measured", "hil report")
    lines += [f"`dbc/powertrain.dbc`: {len(net.messages)} frames at "
              f"{net.bitrate_bit_s // 1000} kbit/s. Worst-case load assumes maximal bit "
              "stuffing (`hil busload`).", "",
              "| ID | message | sender -> receivers | cycle ms | bytes | E2E | SecOC | "
              "worst-case load % |", "|---|---|---|---|---|---|---|---|"]
    for name, frac in load.per_message.items():
        s = net.spec(name)
        e2e = f"P01, ID 0x{s.e2e.data_id:04X}" if s.e2e else "-"
        sec = (f"{s.secoc.mac_bits}-bit MAC, {s.secoc.tx_bits}-bit freshness"
               if s.secoc else "-")
        lines.append(f"| 0x{s.frame_id:03X} | {name} | {', '.join(s.senders)} -> "
                     f"{', '.join(s.receivers) or '-'} | {s.cycle_s * 1e3:g} | {s.length} | "
                     f"{e2e} | {sec} | {100 * frac:.2f} |")
    lines += [f"| | total | | | | | | {100 * load.total:.2f} |", ""]
    with tempfile.TemporaryDirectory() as tmp:
        log = str(Path(tmp) / "s1.blf")
        run(RunSpec(scenario_with("tip-in", {}), _cal(), mode="lockstep",
                    bus=BusSpec("virtual"), logs=(log,)))
        dec = decode_log(log)
    lines += [f"Measured on a lock-step S1 log (`hil run tip-in --lockstep -i virtual --log "
              f"s1.blf`, then `hil decode s1.blf`): {len(dec.rows)} frames in "
              f"{dec.duration_s:.2f} s of bus time, bus load {dec.bus_load_pct:.1f} %.", "",
              "| message | count | cycle ms | jitter ms | DBC ms | late | early | E2E errors |",
              "|---|---|---|---|---|---|---|---|"]
    for name, st in dec.stats.items():
        lines.append(f"| {name} | {st.count} | {_f(st.cycle_ms, 4)} | {_f(st.jitter_ms)} | "
                     f"{st.dbc_cycle_ms:g} | {st.violations} | {st.early} | {st.e2e_errors} |")
    return lines


def _rig_page() -> list[str]:
    lines = _header("The rig, measured", "hil report")
    scenario = scenario_with("tip-in", {})
    lock = run(RunSpec(scenario, _cal(), mode="lockstep"))
    rt = run(RunSpec(scenario, _cal(), mode="realtime"))
    lines += ["S1 over the loopback relay with plant and ECU as processes (`hil run tip-in "
              "--lockstep`, `hil run tip-in`). One real-time run: the spread between runs is "
              "in `python bench/bench_realtime_kpis.py --runs N`.", "",
              "| figure | lock-step | real time |", "|---|---|---|"]
    kl, kr = trace_kpis(lock.trace), trace_kpis(rt.trace)
    for key in ("overshoot_pct", "settling_s", "slip_area_rad", "relock_s"):
        lines.append(f"| {key} | {_f(kl[key])} | {_f(kr[key])} |")
    lines.append(f"| wall s (x real time) | {lock.wall_s:.2f} "
                 f"({scenario.duration_s / lock.wall_s:.1f}x) | {rt.wall_s:.2f} |")
    errors = {k: n for k, n in rt.error_counts().items() if n}
    lines += ["", f"Real-time error counters: {errors or 'all 0'}.", "",
              "| real-time timing, ms | p50 | p99 | max |", "|---|---|---|---|"]
    for what, q in (("ECU step lateness (jitter)", rt.ecu.get("jitter_ms")),
                    ("ECU sampling delay (engine frame age)", rt.ecu.get("sample_age_ms")),
                    ("ECU reply to the period marker, at the plant", rt.plant.get("reply_ms"))):
        q = q or {}
        lines.append(f"| {what} | {_f(q.get('p50'))} | {_f(q.get('p99'))} | "
                     f"{_f(q.get('max'))} |")
    lines += ["", f"ECU overruns {rt.ecu.get('overruns', 0)}; plant steps more than 2 ms late "
              f"{rt.plant.get('overruns', 0)} (latest {rt.plant.get('max_lateness_ms', 0):.1f} "
              f"ms, paused {rt.plant.get('paused_ms', 0):.1f} ms)."]
    return lines


def _timed(fn: Callable[[], Any], repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


@contextlib.contextmanager
def _plant(choice: str) -> Iterator[None]:
    """Every run inside on the ``choice`` plant (``ANTISHUFFLE_PLANT``)."""
    from plant.compiled import ENV_VAR

    saved = os.environ.get(ENV_VAR)
    os.environ[ENV_VAR] = choice
    try:
        yield
    finally:
        if saved is None:
            del os.environ[ENV_VAR]
        else:
            os.environ[ENV_VAR] = saved


def _plant_step_s(runner: Any, n: int = 5000) -> float:
    return _timed(lambda: runner.advance(4000.0, n), 1) / n


def _performance_page() -> list[str]:
    from ecu.core import initial_state, step
    from ecu.io import inputs_from_raw
    from plant.runner import PlantRunner

    lines = _header("Performance, measured", "hil report")
    cal = _cal()
    s1 = scenario_with("tip-in", {"duration_s": 60.0})
    short = scenario_with("tip-in", {"duration_s": 10.0})
    rows = []
    for choice in ("python", "compiled"):
        with _plant(choice):
            run(RunSpec(short, cal, mode="mil"))  # the compiled plant loaded
            mil = _timed(lambda: run(RunSpec(s1, cal, mode="mil")), 3)
            virt = _timed(lambda: run(RunSpec(short, cal, mode="lockstep",
                                              bus=BusSpec("virtual"))), 2)
        t_plant = _plant_step_s(PlantRunner(short, compiled=choice == "compiled"))
        rows += [f"| in-process loop (`--mil`), S1 60 s simulated, {choice} plant | "
                 f"{mil:.2f} s wall, {60.0 / mil:.0f}x real time |",
                 f"| lock-step over python-can `virtual`, S1 10 s, {choice} plant | "
                 f"{virt:.2f} s wall, {10.0 / virt:.1f}x real time |",
                 f"| plant step (1 ms of driveline, its record included), {choice} | "
                 f"{t_plant * 1e6:.2f} us |"]
    raw = inputs_from_raw(PlantRunner(short).sensor_raw())
    n = 5000

    def ecu_steps() -> None:
        st = initial_state(cal)
        for _ in range(n):
            st, _o = step(st, raw, cal)

    t_ecu = _timed(ecu_steps) / n
    lines += ["Best of 2-3 runs each, in this process, start-up excluded (the compiled plant's "
              "machine code already loaded; `python bench/bench_mil.py` also times whole "
              "commands).", "", "| figure | value |", "|---|---|", *rows,
              f"| ECU core step (one 10 ms period, in IDLE) | {t_ecu * 1e6:.1f} us |", "",
              "Which plant a run gets: `ANTISHUFFLE_PLANT` = `auto` (default: compiled for "
              "studies' workers and runs of 40 s or more), `python` or `compiled`.", "",
              "Benchmarks with more detail (run on demand): `make bench`."]
    return lines


def _tour_page(out: Path) -> list[str]:
    """One run, its plot and its decoded log."""
    from hil.rig.rundir import write_run_dir

    lines = _header("A 30-second tour", "hil report")
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp)
        spec = RunSpec(scenario_with("tip-in", {}), _cal(), mode="lockstep",
                       bus=BusSpec("virtual"), logs=(str(run_dir / "run.blf"),))
        res = run(spec)
        k = trace_kpis(res.trace)
        write_run_dir(run_dir, spec, res, {"kpis": k})
        (out / "tour.png").write_bytes((run_dir / "plot.png").read_bytes())
        shot = _report_screenshot(run_dir / "report.html", out / "tour-report.png")
        dec = decode_log(run_dir / "run.blf")
    lines += ["    hil run tip-in --lockstep -i virtual --out out/s1", "",
              "runs S1 (a 10 -> 90 Nm tip-in in 1st gear) with the plant and the ECU on a "
              "python-can bus, one ECU period per harness sync, and prints its KPIs:", "",
              "| overshoot % | first peak % | settling s | slip area rad | relock s |",
              "|---|---|---|---|---|",
              f"| {_f(k['overshoot_pct'])} | {_f(k['shunt_pct'])} | {_f(k['settling_s'])} | "
              f"{_f(k['slip_area_rad'])} | {_f(k['relock_s'])} |", "",
              "`out/s1/plot.png` (also `hil plot out/s1`):", "", "![S1](tour.png)", "",
              "`out/s1/report.html`, the same panels zoomable and linked on time, the KPIs "
              "and the bus statistics (one file, opens offline; a screenshot by headless "
              "Chromium):", "", shot, "",
              "    hil run tip-in --live", "",
              "serves the live view on 127.0.0.1 while the run goes (the URL on stderr; "
              "`hil live -i relay -c HOST:PORT` attaches to any bus). After a real-time S1:",
              "", _live_screenshot(out / "tour-live.png"), "",
              "    hil decode out/s1/run.blf --csv out/s1/decoded.csv", "",
              f"reads the log back with the DBC: {len(dec.rows)} frames, "
              f"{dec.duration_s:.2f} s of bus time, {dec.bus_load_pct:.1f} % bus load; the "
              "first engine frame after the tip-in, decoded:", ""]
    event = next(r for r in dec.rows if r["message"] == "EMS_1" and
                 (r["sim_time_s"] or 0.0) >= spec.scenario.event_s + 0.05)
    lines += ["| signal | value |", "|---|---|"]
    lines += [f"| {key} | {_f(val, 6)} |" for key, val in event.items()]
    return lines


def _live_screenshot(png: Path) -> str:
    """The live page after a real-time S1 (``hil bus``, ``hil live`` on it, ``hil run -i
    relay``: the live server outlives the run, so the page shows all of it), or why not."""
    import re
    import subprocess

    from hil.analysis.screenshot import live_screenshot
    from hil.live.server import LiveProcess

    bus = subprocess.Popen([sys.executable, "-m", "hil", "bus"], stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True)
    live = None
    try:
        assert bus.stderr is not None
        found = re.search(r"-c (127\.0\.0\.1:\d+)", bus.stderr.readline())
        if found is None:
            return "(no screenshot: hil bus did not start)"
        channel = found.group(1)
        live = LiveProcess("relay", channel)
        subprocess.run([sys.executable, "-m", "hil", "run", "tip-in", "--realtime", "-i",
                        "relay", "-c", channel, "--param", "duration_s=3"], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120)
        live_screenshot(live.url, png, "Bokeh.documents[0].get_model_by_name('accel_m_s2')"
                        ".data.t.length > 100")
    except (HilError, subprocess.SubprocessError) as exc:
        return f"(no screenshot: {exc})"
    finally:
        if live is not None:
            live.stop()
        bus.terminate()
        bus.wait(timeout=30)
    return f"![the live view]({png.name})"


def _report_screenshot(report: Path, png: Path) -> str:
    """The report's picture for the page (Markdown), or why there is none."""
    from hil.analysis.screenshot import screenshot

    try:
        screenshot(report, png)
    except HilError as exc:
        return f"(no screenshot: {exc})"
    return f"![report.html]({png.name})"


#: page file -> its writer (each runs what it reports)
PAGES: dict[str, Callable[[], list[str]]] = {
    "plant.md": _plant_page, "closed-loop.md": _closed_loop_page, "bus.md": _bus_page,
    "rig.md": _rig_page, "performance.md": _performance_page}


def write_report(out_dir: str | Path, pages: Sequence[str] | None = None,
                 progress: Callable[[str], None] | None = None) -> list[Path]:
    """Write the measured pages (all, or ``pages``) into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in pages or [*PAGES, "tour.md"]:
        if progress is not None:
            progress(name)
        lines = _tour_page(out) if name == "tour.md" else PAGES[name]()
        path = out / name
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        written.append(path)
    print(f"wrote {', '.join(p.name for p in written)} in {out}", file=sys.stderr)
    return written
