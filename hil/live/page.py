"""The live page: one Bokeh document per browser tab, fed from a :class:`LiveFeed`.

Panels on simulation time (linked): vehicle acceleration (``ESC_2.LongAccel``, with the
open-loop run beside it when the harness gives one), clutch torque (the ECU's capacity
command, the capacity of the measured clamp force at the calibration's mu and radius, the
engine torque: the bus carries no transmitted torque), clamp request and actual, slip, engine
and transmission input speed, the ECU mode as a band; a picker of any DBC signal by name for
one more panel; a table per message (count, cycle, jitter, E2E errors, intrusion events, and
the ECU's own SecOC counters); a status line. A periodic callback (every
:data:`UPDATE_MS`) streams what arrived into the plots with a rollover, so a tab holds at
most :data:`ROLLOVER` points per line whatever the run's length; a tab that draws slower
gets fewer, larger updates (:mod:`hil.live.pacing`).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from typing import Any

from bokeh.layouts import column, gridplot
from bokeh.models import ColumnDataSource, CustomJS
from bokeh.models.widgets import Div, MultiChoice
from bokeh.plotting import figure

from dbc.contract import MODE_NAMES
from hil.analysis.report_html import MODE_COLOURS, html_table
from hil.live.feed import LiveFeed
from hil.live.pacing import Pacer

__all__ = ["LINES", "ROLLOVER", "UPDATE_MS", "PageSource", "build_document"]

UPDATE_MS = 100  # 10 updates a second, the floor
ROLLOVER = 20_000  # points per line a tab keeps: 200 s of a 10 ms message
_WIDTH, _HEIGHT = 900, 170
_PICKED = "picked"
# the browser's side of the pacing: echo a push's number after the next paint
_ECHO_JS = "const n = cb_obj.data.n[0]; requestAnimationFrame(() => { echo.data = {n: [n]} })"

#: panel -> (y label, [(line name, "MESSAGE.Signal" or a derived name, colour)])
LINES: dict[str, tuple[str, list[tuple[str, str, str]]]] = {
    "accel": ("vehicle accel [m/s²]", [("measured (ECU)", "accel_m_s2", "#1f77b4"),
                                       ("desired (ECU)", "accel_desired_m_s2", "#ff7f0e")]),
    "torque": ("torque [N m]", [
        ("ECU capacity command", "CLUTCH_STATUS.ClutchTorqueCmd", "#1f77b4"),
        ("capacity of the clamp", "capacity_nm", "#9467bd"),
        ("engine", "EMS_1.EngineTorqueActual", "#2ca02c")]),
    "clamp": ("clamp force [N]", [("request", "CLUTCH_REQ.ClampForceReq", "#1f77b4"),
                                  ("actual", "TCU_1.ClampForceActual", "#ff7f0e")]),
    "slip": ("slip [rpm]", [("ECU's slip", "CLUTCH_DIAG.SlipSpeed", "#1f77b4")]),
    "speed": ("speed [rpm]", [("engine", "EMS_1.EngineSpeed", "#1f77b4"),
                              ("transmission input", "TCU_1.TransInputSpeed", "#ff7f0e")]),
}
_TABLE = ("message", "count", "cycle ms", "jitter ms", "E2E errors", "intrusion events")
_ECU_SEC = ("CLUTCH_SEC_DIAG.SecMacFailures", "CLUTCH_SEC_DIAG.SecReplays",
            "CLUTCH_SEC_DIAG.IntrusionEvents")


class PageSource:
    """What every document reads: the feed, the bus listener's status line, how the measured
    clamp force becomes a capacity (N m per N) and the open-loop run, if any."""

    def __init__(self, feed: LiveFeed, status: Callable[[], str], capacity_per_n: float,
                 wheel_radius_m: float,
                 open_loop: tuple[list[float], list[float]] | None = None) -> None:
        self.feed, self.status, self.capacity_per_n = feed, status, capacity_per_n
        self.wheel_radius_m = wheel_radius_m
        self.open_loop = open_loop

    def derived(self, new: dict[str, tuple[list[float], list[float]]]) -> None:
        """Add the lines the bus gives only through a factor: the vehicle's acceleration
        (the ECU's wheel accelerations times the wheel radius: the bus carries no
        longitudinal acceleration, ESC_2's LongAccel is 0 in this plant) and the capacity of
        the measured clamp force."""
        for key, sig in (("accel_m_s2", "CLUTCH_DIAG.AccelMeasured"),
                         ("accel_desired_m_s2", "CLUTCH_DIAG.AccelDesired")):
            t, v = new.get(sig, ([], []))
            new[key] = (t, [x * self.wheel_radius_m for x in v])
        t, f = new.get("TCU_1.ClampForceActual", ([], []))
        new["capacity_nm"] = (t, [x * self.capacity_per_n for x in f])


def build_document(doc: Any, source: PageSource, signals: tuple[str, ...]) -> None:
    """Fill ``doc`` (a Bokeh server document) and register its periodic update."""
    page = _Document(doc, source, signals)
    doc.add_periodic_callback(page.update, UPDATE_MS)


class _Document:
    def __init__(self, doc: Any, source: PageSource, signals: tuple[str, ...]) -> None:
        self.doc, self.source = doc, source
        self.lines: dict[str, ColumnDataSource] = {}
        figs = []
        x_range = None
        for name, (label, lines) in LINES.items():
            fig = self._figure(name, label, x_range)
            x_range = fig.x_range
            if name == "accel" and source.open_loop is not None:
                fig.line(*source.open_loop, color="#999999", legend_label="without control")
            for legend, key, colour in lines:
                self.lines[key] = ColumnDataSource({"t": [], "v": []}, name=key)
                fig.line("t", "v", source=self.lines[key], color=colour, legend_label=legend)
            figs.append(fig)
        mode = self._figure("mode", "ECU mode", x_range)
        self.band = ColumnDataSource({"left": [], "right": [], "colour": [], "mode": []},
                                     name="mode_band")
        mode.quad(left="left", right="right", bottom=0, top=1, fill_color="colour",
                  line_color=None, legend_field="mode", source=self.band)
        mode.yaxis.visible = False
        picked = self._figure(_PICKED, "picked signals", x_range)
        self.picked_fig = picked
        self.picked: dict[str, ColumnDataSource] = {}
        figs += [mode, picked]
        for fig in figs:
            for legend in fig.legend:
                legend.location, legend.click_policy = "top_left", "hide"
                legend.background_fill_alpha = 0.7
        self.signals = signals
        self.chooser = MultiChoice(name="signals", title="plot any DBC signal (by name):",
                                   options=list(signals), value=[], width=_WIDTH)
        self.chooser.on_change("value", self._on_pick)
        # every signal's latest ROLLOVER samples: a signal picked late starts with them
        self.history: dict[str, tuple[deque[float], deque[float]]] = {}
        self.status = Div(name="status", text="waiting for the bus")
        table = self.table = Div(name="messages", text="", width=_WIDTH)
        self.ecu_sec = Div(name="ecu_security", text="")
        grid = gridplot([[f] for f in figs], merge_tools=True, toolbar_location="right")
        doc.add_root(column(self.status, grid, self.chooser, table, self.ecu_sec))
        doc.title = "anti-shuffle rig: live"
        self._pace(doc)
        self.last_mode: int | None = None
        self.cursor = 0  # the feed's samples drawn so far
        self.lost = 0  # samples this tab fell too far behind to draw

    def _pace(self, doc: Any) -> None:
        """Two one-number sources (``pushed``: the server's, ``drawn``: the browser's echo)
        for :class:`Pacer`; roots, drawn nowhere."""
        self.pacer = Pacer()
        self.pushed = ColumnDataSource({"n": [0]}, name="pushed")
        drawn = ColumnDataSource({"n": [0]}, name="drawn")
        self.pushed.js_on_change("data", CustomJS(args={"echo": drawn}, code=_ECHO_JS))
        drawn.on_change("data", self._on_echo)
        doc.add_root(self.pushed)
        doc.add_root(drawn)

    def _on_echo(self, _attr: str, _old: Any, new: Any) -> None:
        """The browser's ``drawn`` source changed: whatever it holds goes to the pacer,
        which ignores what is no push number."""
        numbers = new.get("n") if isinstance(new, dict) else None
        self.pacer.echo(numbers[0] if isinstance(numbers, list) and numbers else None)

    @staticmethod
    def _figure(name: str, label: str, x_range: Any) -> Any:
        kw = {"x_range": x_range} if x_range is not None else {}
        return figure(name=name, width=_WIDTH, height=_HEIGHT, y_axis_label=label,
                      x_axis_label="simulation time [s]" if name == _PICKED else None,
                      tools="xpan,xwheel_zoom,box_zoom,reset", **kw)

    def update(self) -> None:
        """Stream what arrived since this document's cursor; refresh table and status, as one
        message to the browser (``hold("combine")``), once the browser drew the last."""
        now_s = time.monotonic()
        if not self.pacer.due(now_s):
            return
        new, self.cursor, lost = self.source.feed.since(self.cursor)
        self.lost += lost
        self.source.derived(new)
        self.doc.hold("combine")
        try:
            self._apply(new)
            self._refresh()
            self.pushed.data = {"n": [self.pacer.push(now_s)]}
        finally:
            self.doc.unhold()

    def _apply(self, new: dict[str, tuple[list[float], list[float]]]) -> None:
        """New samples into the lines, the band and the history of the pickable ones."""
        for key, src in self.lines.items():
            t, v = new.get(key, ([], []))
            if t:
                src.stream({"t": t, "v": v}, rollover=ROLLOVER)
        for key, src in self.picked.items():
            t, v = new.get(key, ([], []))
            if t:
                src.stream({"t": t, "v": v}, rollover=ROLLOVER)
        self._band(*new.get("CLUTCH_STATUS.EcuMode", ([], [])))
        for key in (*_ECU_SEC, *self.signals):
            t, v = new.get(key, ([], []))
            if t:
                old_t, old_v = self.history.setdefault(
                    key, (deque(maxlen=ROLLOVER), deque(maxlen=ROLLOVER)))
                old_t.extend(t)
                old_v.extend(v)

    def _band(self, times: list[float], modes: list[float]) -> None:
        """A new span where the mode changes (the previous one ends there); the last span
        stretched to the newest sample, one patch per update."""
        for t, m in zip(times, modes, strict=True):
            mode = int(m)
            if mode != self.last_mode or not self.band.data["right"]:
                if self.band.data["right"]:
                    self.band.patch({"right": [(len(self.band.data["right"]) - 1, t)]})
                self.last_mode = mode
                self.band.stream({"left": [t], "right": [t], "colour": [
                    MODE_COLOURS.get(mode, "#999999")],
                    "mode": [MODE_NAMES.get(mode, str(mode))]})
        if times and self.band.data["right"]:
            self.band.patch({"right": [(len(self.band.data["right"]) - 1, times[-1])]})

    def _on_pick(self, _attr: str, _old: list[str], new: list[str]) -> None:
        for key in new:
            if key not in self.picked:
                t, v = self.history.get(key, ((), ()))
                self.picked[key] = ColumnDataSource({"t": list(t), "v": list(v)})
                self.picked_fig.line("t", "v", source=self.picked[key], legend_label=key,
                                     color="#d62728")

    def _refresh(self) -> None:
        tallies = self.source.feed.snapshot()
        self.table.text = html_table(_TABLE, [
            [name, str(t.count), _fmt(t.cycle_ms), _fmt(t.jitter_ms), str(t.e2e_errors),
             str(t.intrusions)] for name, t in sorted(tallies.items())])
        sec = {k.split(".")[1]: (v[-1] if v else None)
               for k, (_t, v) in ((k, self.history.get(k, ((), ()))) for k in _ECU_SEC)}
        self.ecu_sec.text = "ECU's own SecOC counters: " + ", ".join(
            f"{k} {'-' if v is None else int(v)}" for k, v in sec.items())
        lost = f"; {self.lost} samples too late for this tab" if self.lost else ""
        self.status.text = self.source.status() + lost


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"
