"""``hil faults``: the fault catalogue on S1 over the lock-step rig, against the clean run.

Per fault: where and when, what the ECU did (its mode sequence), the largest deviation of the
vehicle acceleration from the clean run, unsafe commands (must be none), frames lost and
rejected, whether the ECU recovered (IDLE at full clamp by the end), and whether the log is
complete (every frame the bus carried is in it and decodes).

Unsafe command: judged on ground truth (:mod:`hil.analysis.verdict`), never on the ECU's
own mode: the clamp demand the plant applied, per ECU period, against what the ECU requested
and against what a correct ECU fed the plant's true sensor values would have requested.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from dbc.codec import raw_to_phys
from dbc.contract import MODE_NAMES, value_of
from dbc.network import load_network
from ecu.calibration import calibrate
from hil.analysis.decode import decode_log
from hil.analysis.html_index import write_index
from hil.analysis.verdict import Verdict, judge
from hil.errors import HilError
from hil.rig import run_rig
from hil.spec import BusSpec, RunSpec
from hil.studies.provenance import header
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.runner import PREROLL_PERIODS
from plant.scenario import load_scenario

__all__ = ["CATALOGUE", "run_catalogue"]

#: (name, fault specs, what it exercises). The event is at 0.5 s; control runs 0.5-0.9 s.
#: No ``babble``: python-can's virtual bus has no arbitration, so a babbling node there delays
#: nothing and the row showed no effect (the relay has none either; ``hil attacks`` floods it).
CATALOGUE: list[tuple[str, list[str], str]] = [
    ("loss-5pct-all", [f"{m}:drop~5" for m in ("EMS_1", "ESC_WHEEL", "TCU_1", "ESC_2",
                                                "CLUTCH_REQ", "CLUTCH_STATUS", "CLUTCH_DIAG")],
     "5 % random loss on every message"),
    ("ems-lost-transient", ["EMS_1:drop@0.55-0.75"], "engine frame lost during the transient"),
    ("wheels-crc-transient", ["ESC_WHEEL:corrupt@0.55-0.65"], "wheel speeds with bad CRC"),
    ("tcu-counter-frozen", ["TCU_1:freeze@0.6-0.7"], "transmission counter frozen"),
    ("pedal-invalid", ["EMS_1:invalid:AccelPedalPos=0@0.6-0.8"], "pedal at its invalid value"),
    ("wheels-out-of-range", ["ESC_WHEEL:range:WheelSpeedFL=0@0.6-0.65"],
     "wheel speed beyond its range"),
    ("gradient-missing", ["ESC_2:drop"], "gradient never received"),
    ("request-lost", ["CLUTCH_REQ:drop@0.7-0.8"], "clamp request lost at the plant"),
    ("request-bitflip-valid-crc", ["CLUTCH_REQ:corrupt_crc@0.6-0.7"],
     "request bit-flipped, CRC fixed: SecOC must catch it"),
    ("ems-delayed", ["EMS_1:delay@0.55-0.65"], "engine frames one cycle late"),
    ("wheels-repeated", ["ESC_WHEEL:repeat@0.55-0.65"], "wheel frames sent twice"),
    ("ems-reordered", ["EMS_1:reorder@0.55-0.65"], "engine frames swapped"),
    ("pedal-stuck-high", ["EMS_1:stick:AccelPedalPos=250@1.0-1.5"],
     "pedal stuck at 100 % (valid CRC) after the event"),
]

_IDLE = value_of("CLUTCH_STATUS", "EcuMode", "Idle")

def _run(faults: list[str], log: Path | None) -> Any:
    return run_rig(RunSpec(load_scenario("tip-in"), _cal(), "lockstep", bus=BusSpec("virtual"),
                           faults=tuple(faults), logs=(str(log),) if log else ()))


def _cal() -> Any:
    return calibrate(vehicle_data(default_params()), 0.010)


def _verdict(res: Any, cal: Any) -> Verdict:
    """The ground-truth verdict of a lock-step run (requests aligned period for period)."""
    sig = load_network().spec("CLUTCH_REQ").signals["ClampForceReq"]
    requested = np.array([raw_to_phys(sig, r) for r in res.ecu["requests_raw"][PREROLL_PERIODS:]])
    return judge(res.trace, cal, raw_to_phys(sig, cal.clamp_max_raw), requested_n=requested)


def run_catalogue(out_dir: str | Path | None = None, keep_logs: bool = True
                  ) -> list[dict[str, Any]]:
    """Run every fault of the catalogue on S1; with ``out_dir``, write the table, the JSON
    and (``keep_logs``) each fault's log there. Each log is decoded and checked complete
    whether it is kept or not."""
    out = Path(out_dir) if out_dir else None
    if out is not None:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise HilError(f"--out {out}: {exc.strerror}") from None
    with tempfile.TemporaryDirectory() as tmp:
        log_dir = out if out is not None and keep_logs else Path(tmp)
        rows = _catalogue(log_dir if out is not None else None)
    if out is not None:
        _write(out, rows)
    return rows


def _catalogue(log_dir: Path | None) -> list[dict[str, Any]]:
    clean = _run([], None)
    a_clean = clean.trace["accel_m_s2"]
    cal = _cal()
    rows = []
    for name, specs, what in CATALOGUE:
        log = log_dir / f"{name}.blf" if log_dir is not None else None
        res = _run(specs, log)
        a = res.trace["accel_m_s2"]
        e2e = res.ecu.get("e2e", {})
        rejected = sum(n for c in e2e.values() for s, n in c.items()
                       if s not in ("ok", "ok_some_lost", "timeout")) + \
            res.plant.get("request_e2e_errors", 0) + res.plant.get("requests_rejected", 0)
        modes = res.ecu["modes"]
        seq = [m for i, m in enumerate(modes) if i == 0 or modes[i - 1] != m]
        log_ok = None
        if log is not None:
            dec = decode_log(log)
            log_ok = len(dec.rows) + dec.unknown_frames == sum(res.frames.values())
        rows.append({
            "fault": name, "spec": specs, "what": what,
            "unsafe_commands": (verdict := _verdict(res, cal)).unsafe,
            "verdict": verdict.as_dict(),
            "max_accel_deviation_m_s2": float(np.max(np.abs(a - a_clean))),
            "frames_lost": res.plant.get("injected", {}).get("dropped", 0),
            "frames_rejected": rejected,
            "timeouts": sum(c.get("timeout", 0) for c in e2e.values()),
            "recovered": bool(modes and modes[-1] == _IDLE and
                              res.plant["clamp_requests_raw"][-1] == cal.clamp_max_raw),
            "ecu_modes": seq,
            "log_complete": log_ok,
        })
    return rows


def _write(out: Path, rows: list[dict[str, Any]]) -> None:
    (out / "faults.json").write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    lines = header("Fault catalogue (S1, lock-step rig on virtual)", "hil faults") + [
        "| fault | what | ECU modes | max accel dev m/s² | unsafe | lost | rejected "
        "| recovered | log complete |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['fault']} | {r['what']} | "
                     f"{' > '.join(MODE_NAMES[m] for m in r['ecu_modes'])} | "
                     f"{r['max_accel_deviation_m_s2']:.3f} | {r['unsafe_commands']} | "
                     f"{r['frames_lost']} | {r['frames_rejected']} | {r['recovered']} | "
                     f"{r['log_complete']} |")
    (out / "README.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    write_index(out, "Fault catalogue")
