"""Reading a CAN log back with the DBC: physical signals per frame, and per-message statistics.

Any log python-can reads (``.blf``, ``.asc``, ``.log``, ``.csv``, ``.mf4`` ...). Cycle times
are measured on the log's clock: wall time in real time, the bus's own clock in lock-step
(:mod:`hil.rig.bustime`). Each row also carries the simulation time, from the latest
``HARNESS_SYNC`` (``SimTime``) plus the log time since it. The pre-roll's syncs all say 0:
their time is counted back from the scenario's start in steps (negative, one period per
step), and frames before the first sync are timed from it, so every frame has one.

Statistics per message: count, mean cycle time and its jitter (standard deviation), frames
late (a gap longer than 1.5x the DBC cycle) and early (shorter than half of it: sent faster
than its cycle), E2E errors (the receive checker run over the log), and the measured bus load
(worst-case stuffed frame lengths over the log's duration, at the DBC's bit rate).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import can

from dbc.busload import frame_bits_worst_case
from dbc.contract import SYNC_END_OF_RUN, SYNC_PROBE
from dbc.e2e import E2EChecker, E2EStatus
from dbc.network import Network, load_network
from hil.errors import HilError

__all__ = ["DecodedLog", "MessageStats", "decode_log", "write_csv"]

_VIOLATION_FACTOR = 1.5
_EARLY_FACTOR = 0.5


@dataclass
class MessageStats:
    name: str
    count: int = 0
    cycle_ms: float | None = None
    jitter_ms: float | None = None
    violations: int = 0  # gaps longer than 1.5x the DBC cycle (late)
    early: int = 0  # gaps shorter than half the DBC cycle (sent faster than its cycle)
    e2e_errors: int = 0
    dbc_cycle_ms: float | None = None


@dataclass
class DecodedLog:
    rows: list[dict[str, Any]] = field(default_factory=list)  # time_s, sim_time_s, message, ...
    stats: dict[str, MessageStats] = field(default_factory=dict)
    unknown_frames: int = 0
    duration_s: float = 0.0
    bus_load_pct: float = 0.0
    time_base: str = "log"

    def series(self, message: str, signal: str, clock: str = "sim_time_s") -> tuple[
            list[float], list[float]]:
        ts, vs = [], []
        for r in self.rows:
            if r["message"] == message and signal in r and r[clock] is not None:
                ts.append(r[clock])
                vs.append(r[signal])
        return ts, vs


def _read(path: Path) -> list[can.Message]:
    """Every frame of a log; an empty, unreadable or truncated log is an error, not 0 frames."""
    if not path.exists():
        raise HilError(f"log {path}: no such file")
    try:
        reader = can.LogReader(str(path))
        msgs = list(reader)
    except Exception as exc:  # noqa: BLE001 - each reader raises its own kind
        raise HilError(f"log {path}: cannot be read as a CAN log ({exc})") from None
    if path.suffix.lower() == ".blf":
        # a BLF header states the file's size when it was closed (python-can's BLFReader
        # keeps it as ``file_size``); a shorter file lost its end
        declared = getattr(reader, "file_size", 0)
        if declared and path.stat().st_size < declared:
            raise HilError(f"log {path}: truncated ({path.stat().st_size} of {declared} "
                           f"bytes; {len(msgs)} frames readable)")
    if not msgs:
        raise HilError(f"log {path}: no CAN frames in it (expected a log python-can reads: "
                       ".blf, .asc, .log, .csv, .mf4 ...)")
    return msgs


def decode_log(path: str | Path, net: Network | None = None) -> DecodedLog:
    net = net or load_network()
    msgs = _read(Path(path))
    out = DecodedLog()
    if not msgs:
        return out
    sync_times = _sync_times(msgs, net)
    has_sync = bool(sync_times)
    out.time_base = "log"
    checkers = {s.frame_id: E2EChecker(s.e2e) for s in net.messages.values() if s.e2e}
    times: dict[str, list[float]] = {}
    t_first = msgs[0].timestamp
    sim_at, sim = next(((msgs[i].timestamp, t) for i, t in sync_times.items()), (t_first, 0.0))
    bits = 0
    for i, m in enumerate(msgs):
        spec = net.by_id.get(m.arbitration_id)
        bits += frame_bits_worst_case(len(m.data))
        if spec is None or m.is_extended_id:
            out.unknown_frames += 1
            continue
        try:
            values = cast(dict[str, float], net.cantools_by_id[spec.frame_id].decode(
                bytes(m.data), decode_choices=False))  # choices off: numbers only
        except Exception:  # noqa: BLE001 - a bad frame is counted, not fatal
            out.unknown_frames += 1
            continue
        if i in sync_times:
            sim, sim_at = sync_times[i], m.timestamp
        st = out.stats.setdefault(spec.name, MessageStats(spec.name,
                                                          dbc_cycle_ms=spec.cycle_s * 1e3))
        st.count += 1
        # simulation time of this frame: the last sync's (before the first, the first's),
        # plus the log time since that sync (frames between syncs are not all at the sync's
        # instant in a real-time run)
        clock = sim + (m.timestamp - sim_at) if has_sync else m.timestamp - t_first
        times.setdefault(spec.name, []).append(m.timestamp - t_first)
        chk = checkers.get(spec.frame_id)
        if chk is not None:
            status = chk.check(bytes(m.data), clock)
            if status not in (E2EStatus.OK, E2EStatus.OK_SOME_LOST):
                st.e2e_errors += 1
        row = {"time_s": m.timestamp - t_first, "sim_time_s": clock if has_sync else None,
               "message": spec.name}
        row.update({k: float(v) for k, v in values.items()})
        out.rows.append(row)
    out.duration_s = msgs[-1].timestamp - t_first
    if out.duration_s > 0:
        out.bus_load_pct = 100.0 * bits / out.duration_s / net.bitrate_bit_s
    for name, ts in times.items():
        _cycle_stats(out.stats[name], ts)
    return out


def _sync_times(msgs: list[can.Message], net: Network) -> dict[int, float]:
    """Simulation time of each step sync, by its index in ``msgs``: its ``SimTime``, or in
    the pre-roll (``SimTime`` 0 until the scenario starts) its step count back from the
    scenario's start at the scenario's step (``SimTime`` per step). Empty without syncs."""
    spec = net.spec("HARNESS_SYNC")
    codec = net.cantools_by_id[spec.frame_id]
    steps: dict[int, tuple[int, float]] = {}
    for i, m in enumerate(msgs):
        if m.arbitration_id == spec.frame_id and len(m.data) == spec.length:
            try:
                values = cast(dict[str, float], codec.decode(bytes(m.data),
                                                              decode_choices=False))
            except Exception:  # noqa: BLE001 - a bad frame is counted below, not fatal
                continue
            if values["SyncStep"] not in (SYNC_END_OF_RUN, SYNC_PROBE):
                steps[i] = (int(values["SyncStep"]), float(values["SimTime"]))
    pre_roll = [step for step, sim_s in steps.values() if sim_s == 0]
    running = [(step, sim_s) for step, sim_s in steps.values() if sim_s > 0]
    if not pre_roll or not running or running[0][0] <= max(pre_roll):
        return {i: sim_s for i, (_, sim_s) in steps.items()}
    start_step = max(pre_roll)
    step_s = running[0][1] / (running[0][0] - start_step)
    return {i: sim_s if sim_s > 0 else (step - start_step) * step_s
            for i, (step, sim_s) in steps.items()}


def _cycle_stats(st: MessageStats, times_s: list[float]) -> None:
    """Mean cycle, jitter (standard deviation of the gaps), and gaps far beyond or short of
    the DBC cycle, from one message's arrival times."""
    gaps = [b - a for a, b in zip(times_s, times_s[1:], strict=False)]
    if not gaps:
        return
    mean = sum(gaps) / len(gaps)
    st.cycle_ms = mean * 1e3
    st.jitter_ms = math.sqrt(sum((g - mean) ** 2 for g in gaps) / len(gaps)) * 1e3
    if st.dbc_cycle_ms:
        st.violations = sum(g * 1e3 > _VIOLATION_FACTOR * st.dbc_cycle_ms for g in gaps)
        st.early = sum(g * 1e3 < _EARLY_FACTOR * st.dbc_cycle_ms for g in gaps)


def write_csv(decoded: DecodedLog, path: str | Path, net: Network | None = None) -> None:
    """One row per frame: time, simulation time, message, then every signal of the DBC."""
    net = net or load_network()
    columns = ["time_s", "sim_time_s", "message"]
    for spec in net.messages.values():
        columns += [s for s in spec.signals if s not in columns]
    try:
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=columns, restval="")
            w.writeheader()
            for row in decoded.rows:
                w.writerow(row)
    except OSError as exc:
        raise HilError(f"--csv {path}: {exc.strerror}") from None
