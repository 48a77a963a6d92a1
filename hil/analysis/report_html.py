"""A run's interactive report: one self-contained HTML file that opens from disk.

The panels of ``plot.png`` (vehicle acceleration with the open-loop run beside it, clutch
capacity and transmitted torque, clamp request and actual, slip, engine and transmission input
speed, the ECU mode as a band), zoomable and linked on the simulation-time axis, then the KPI
table and, for a run on a bus, the bus statistics of its log. Bokeh draws it; its JavaScript is
inlined from the installed package (``bokeh.resources.INLINE``), so the file needs no server
and no network. Each panel has a ``name`` (:data:`PANELS`) a test can find it by.
"""

from __future__ import annotations

import html
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from bokeh.embed import file_html
from bokeh.layouts import column, gridplot
from bokeh.models import ColumnDataSource
from bokeh.models.widgets import Div
from bokeh.plotting import figure
from bokeh.resources import INLINE

from dbc.contract import MODE_NAMES
from hil.analysis.decode import DecodedLog, decode_log
from hil.errors import HilError
from plant.params import default_params

__all__ = ["MODE_COLOURS", "PANELS", "html_table", "mode_changes", "report_figures",
           "write_report"]

#: panel name -> its y-axis label
PANELS = {
    "accel": "vehicle accel [m/s²]",
    "torque": "torque [N m]",
    "clamp": "clamp force [N]",
    "slip": "slip [rad/s]",
    "speed": "speed [rpm]",
    "mode": "ECU mode",
}
#: one colour per EcuMode (the band's)
MODE_COLOURS = {0: "#bbbbbb", 1: "#d9ead3", 2: "#f4cccc", 3: "#fce5cd", 4: "#cfe2f3",
                5: "#d9d2e9", 6: "#e06666"}
_RPM = 30.0 / math.pi
_WIDTH, _HEIGHT = 900, 190
#: points per series in the file: 1 kHz traces are thinned to this (the shuffle is 2-8 Hz,
#: so 2000 points over a 5 s run keep 50 per period of the fastest)
_MAX_POINTS = 2000


def _thin(series: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    n = len(next(iter(series.values())))
    every = max(1, math.ceil(n / _MAX_POINTS))
    return {k: np.asarray(v)[::every] for k, v in series.items()}


def _figure(name: str, x_range: Any = None) -> Any:
    kw = {"x_range": x_range} if x_range is not None else {}
    return figure(name=name, width=_WIDTH, height=_HEIGHT, y_axis_label=PANELS[name],
                  tools="xpan,xwheel_zoom,box_zoom,reset,save", active_scroll="xwheel_zoom",
                  **kw)


def _legends(figs: list[Any]) -> None:
    """Inside each panel, a click hides a line."""
    for fig in figs:
        for legend in fig.legend:
            legend.location, legend.click_policy = "bottom_right", "hide"
            legend.background_fill_alpha = 0.7


def mode_changes(t_s: Any, mode: Any) -> tuple[list[float], list[int]]:
    """(instant, mode) at the start and at every change of a mode series."""
    m = np.asarray(mode).astype(int)
    if m.size == 0:
        return [], []
    at = [0, *(np.flatnonzero(np.diff(m)) + 1).tolist()]
    return [float(np.asarray(t_s)[i]) for i in at], [int(m[i]) for i in at]


def _clipped(modes: tuple[list[float], list[int]], start_s: float) -> tuple[list[float],
                                                                          list[int]]:
    """The changes from ``start_s`` on (the pre-roll's before it left out), the mode at
    ``start_s`` first."""
    starts, values = modes
    keep = [i for i, t in enumerate(starts) if t > start_s]
    first = max([i for i, t in enumerate(starts) if t <= start_s], default=None)
    if first is not None:
        keep = [first, *keep]
    return [max(starts[i], start_s) for i in keep], [values[i] for i in keep]


def _mode_band(fig: Any, starts_s: list[float], modes: list[int], end_s: float) -> None:
    """The ECU mode as coloured spans, one per stretch of the same mode."""
    src = ColumnDataSource({
        "left": starts_s, "right": [*starts_s[1:], end_s],
        "colour": [MODE_COLOURS.get(m, "#999999") for m in modes],
        "mode": [MODE_NAMES.get(m, str(m)) for m in modes]})
    fig.quad(left="left", right="right", bottom=0, top=1, fill_color="colour",
             line_color=None, legend_field="mode", source=src)
    fig.yaxis.visible = False


def report_figures(trace: dict[str, np.ndarray], open_loop: dict[str, np.ndarray] | None,
                   gear: int, modes: tuple[list[float], list[int]] | None) -> list[Any]:
    """The linked panels for a run's trace (``trace.npz``'s series, SI units); the band from
    ``modes``, (instant, EcuMode) at each change."""
    p = default_params()
    tr = _thin(trace)
    t = tr["t_s"]
    accel = _figure("accel")
    if open_loop is not None:
        ol = _thin(open_loop)
        accel.line(ol["t_s"], ol["accel_m_s2"], color="#999999", legend_label="without control")
    accel.line(t, tr["accel_m_s2"], color="#1f77b4", line_width=2, legend_label="with control")
    torque = _figure("torque", accel.x_range)
    torque.line(t, p.mu_stick * tr["clamp_force_n"] * p.clutch_radius_m, color="#1f77b4",
                legend_label="capacity μ_stick·Fn·rc")
    torque.line(t, tr["clutch_torque_nm"], color="#ff7f0e", legend_label="transmitted Tc")
    torque.line(t, tr["engine_torque_nm"], color="#2ca02c", line_dash="dotted",
                legend_label="engine Tf")
    clamp = _figure("clamp", accel.x_range)
    clamp.line(t, tr["clamp_cmd_n"], color="#1f77b4", legend_label="request")
    clamp.line(t, tr["clamp_force_n"], color="#ff7f0e", legend_label="actual")
    slip = _figure("slip", accel.x_range)
    slip.line(t, tr["slip_rad_s"], color="#1f77b4", legend_label="engine - input")
    speed = _figure("speed", accel.x_range)
    speed.line(t, tr["omega_e_rad_s"] * _RPM, color="#1f77b4", legend_label="engine")
    speed.line(t, tr["omega_t_rad_s"] * p.ratio(gear) * _RPM, color="#ff7f0e",
               legend_label="transmission input")
    mode = _figure("mode", accel.x_range)
    mode.xaxis.axis_label = "simulation time [s]"
    if modes is not None and modes[0]:
        _mode_band(mode, *_clipped(modes, float(t[0])), float(t[-1]))
    figs = [accel, torque, clamp, slip, speed, mode]
    _legends(figs)
    return figs


def html_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A bordered HTML table (the report's and the live page's), every cell escaped."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
                   for r in rows)
    return (f"<table border='1' cellpadding='3' style='border-collapse:collapse'><tr>{head}"
            f"</tr>{body}</table>")


def _table(title: str, header: list[str], rows: list[list[str]], name: str) -> Div:
    return Div(name=name, text=f"<h3>{html.escape(title)}</h3>{html_table(header, rows)}")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "-" if v is None else str(v)


def _bus_table(dec: DecodedLog) -> Div:
    rows = [[s.name, str(s.count), _fmt(s.cycle_ms), _fmt(s.jitter_ms), str(s.violations),
             str(s.e2e_errors)] for s in dec.stats.values()]
    return _table(f"Bus statistics ({dec.duration_s:.2f} s, load {dec.bus_load_pct:.1f} %, "
                  f"{dec.unknown_frames} unknown frames)",
                  ["message", "count", "cycle ms", "jitter ms", "late", "E2E errors"], rows,
                  "bus")


def write_report(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """``report.html`` in ``run_dir`` (``hil run --out``'s folder), written atomically."""
    d = Path(run_dir)
    if not (d / "trace.npz").exists():
        raise HilError(f"run directory {d}: expected trace.npz (written by hil run --out)")
    trace = dict(np.load(d / "trace.npz"))
    open_loop = dict(np.load(d / "open_loop.npz")) if (d / "open_loop.npz").exists() else None
    meta = json.loads((d / "kpis.json").read_text()) if (d / "kpis.json").exists() else {}
    kpis = meta.get("kpis", meta)
    dec = decode_log(d / "run.blf") if (d / "run.blf").exists() else None
    if "ecu_mode" in trace:  # in-process: the mode the plant received each step
        modes = mode_changes(trace["t_s"], trace["ecu_mode"])
    elif dec is not None:  # on a bus: the ECU's CLUTCH_STATUS, on simulation time
        modes = mode_changes(*dec.series("CLUTCH_STATUS", "EcuMode"))
    else:
        modes = None
    figs = report_figures(trace, open_loop, int(meta.get("gear", 1)), modes)
    title = f"{meta.get('scenario', d.name)} ({meta.get('mode', 'run')}, gear "
    title += f"{meta.get('gear', 1)})"
    grid = gridplot([[f] for f in figs], merge_tools=True, toolbar_location="right")
    parts: list[Any] = [Div(text=f"<h2>{html.escape(title)}</h2>"), grid]
    parts.append(_table("KPIs", ["KPI", "value"],
                        [[k, _fmt(v)] for k, v in kpis.items() if not isinstance(v, dict)],
                        "kpis"))
    if dec is not None:
        parts.append(_bus_table(dec))
    target = Path(out) if out else d / "report.html"
    partial = target.with_name(target.name + ".partial")
    partial.write_text(file_html(column(*parts), INLINE, title), encoding="utf-8")
    os.replace(partial, target)
    return target
