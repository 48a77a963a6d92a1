"""The picture an engineer looks at after a tip-in, as one PNG.

From a run directory (``hil run --out DIR``): vehicle acceleration with and without control,
clutch torque capacity and transmitted torque, clamp force (request and actual), slip, engine
and transmission input speed, and the ECU mode from the log. From a log alone: the same from
the decoded frames (acceleration is then the ECU's measured wheel acceleration times rw).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dbc.contract import MODE_NAMES  # noqa: E402
from hil.analysis.decode import decode_log  # noqa: E402
from hil.errors import HilError  # noqa: E402
from plant.params import default_params  # noqa: E402

__all__ = ["plot_log", "plot_run_dir"]

_RPM = 30.0 / math.pi


def _mode_axis(ax: plt.Axes, ts: list[float], modes: list[float]) -> None:
    ax.step(ts, modes, where="post", color="k")
    ax.set_yticks(list(MODE_NAMES), list(MODE_NAMES.values()))
    ax.set_ylabel("ECU mode")


def plot_run_dir(run_dir: str | Path, out: str | Path | None = None) -> Path:
    d = Path(run_dir)
    trace = d / "trace.npz"
    if not trace.exists():
        raise HilError(f"run directory {d}: expected trace.npz (written by hil run --out)")
    tr = dict(np.load(trace))
    ol = dict(np.load(d / "open_loop.npz")) if (d / "open_loop.npz").exists() else None
    p = default_params()
    t = tr["t_s"]
    fig, axes = plt.subplots(6, 1, figsize=(9, 14), sharex=True)
    ax = axes[0]
    if ol is not None:
        ax.plot(ol["t_s"], ol["accel_m_s2"], color="0.6", label="without control")
    ax.plot(t, tr["accel_m_s2"], label="with control")
    ax.set_ylabel("vehicle accel [m/s²]")
    ax.legend(loc="lower right")
    capacity = p.mu_stick * tr["clamp_force_n"] * p.clutch_radius_m
    axes[1].plot(t, capacity, label="capacity μ_stick·Fn·rc")
    axes[1].plot(t, tr["clutch_torque_nm"], label="transmitted Tc")
    axes[1].plot(t, tr["engine_torque_nm"], ":", label="engine Tf")
    axes[1].set_ylabel("torque [N m]")
    axes[1].set_ylim(bottom=min(0.0, float(np.min(tr["clutch_torque_nm"]))) - 5,
                     top=max(150.0, float(np.max(tr["engine_torque_nm"])) + 20))
    axes[1].legend(loc="upper right")
    axes[2].plot(t, tr["clamp_cmd_n"], label="request")
    axes[2].plot(t, tr["clamp_force_n"], label="actual")
    axes[2].set_ylabel("clamp force [N]")
    axes[2].legend(loc="lower right")
    axes[3].plot(t, tr["slip_rad_s"])
    axes[3].set_ylabel("slip [rad/s]")
    axes[4].plot(t, tr["omega_e_rad_s"] * _RPM, label="engine")
    meta = json.loads((d / "kpis.json").read_text()) if (d / "kpis.json").exists() else {}
    n = p.ratio(int(meta.get("gear", 1)))
    axes[4].plot(t, tr["omega_t_rad_s"] * n * _RPM, label="transmission input")
    axes[4].set_ylabel("speed [rpm]")
    axes[4].legend(loc="lower right")
    logs = sorted(d.glob("run.*"))
    if logs:
        dec = decode_log(logs[0])
        ts, modes = dec.series("CLUTCH_STATUS", "EcuMode")
        _mode_axis(axes[5], ts, modes)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{d.name}")
    fig.tight_layout()
    target = Path(out) if out else d / "plot.png"
    fig.savefig(target, dpi=90)
    plt.close(fig)
    return target


def plot_log(log: str | Path, out: str | Path | None = None) -> Path:
    dec = decode_log(log)
    if not dec.rows:
        raise HilError(f"log {log}: no frames of the DBC in it")
    # simulation time where the log has harness syncs (the rig's logs), else log time
    clock = "sim_time_s" if any(r["sim_time_s"] is not None for r in dec.rows) else "time_s"
    rw = default_params().wheel_radius_m
    fig, axes = plt.subplots(5, 1, figsize=(9, 12), sharex=True)
    ts, ys = dec.series("CLUTCH_DIAG", "AccelMeasured", clock)
    axes[0].plot(ts, [y * rw for y in ys], label="measured (ECU)")
    ts, ys = dec.series("CLUTCH_DIAG", "AccelDesired", clock)
    axes[0].plot(ts, [y * rw for y in ys], label="desired (ECU)")
    axes[0].set_ylabel("accel [m/s²]")
    axes[0].legend(loc="lower right")
    ts, ys = dec.series("CLUTCH_STATUS", "ClutchTorqueCmd", clock)
    axes[1].plot(ts, ys, label="Tc command")
    ts, ys = dec.series("EMS_1", "EngineTorqueActual", clock)
    axes[1].plot(ts, ys, ":", label="engine")
    axes[1].set_ylabel("torque [N m]")
    axes[1].legend(loc="upper right")
    for sig, msg, label in (("ClampForceReq", "CLUTCH_REQ", "request"),
                            ("ClampForceActual", "TCU_1", "actual")):
        ts, ys = dec.series(msg, sig, clock)
        axes[2].plot(ts, ys, label=label)
    axes[2].set_ylabel("clamp force [N]")
    axes[2].legend(loc="lower right")
    for sig, msg in (("EngineSpeed", "EMS_1"), ("TransInputSpeed", "TCU_1")):
        ts, ys = dec.series(msg, sig, clock)
        axes[3].plot(ts, ys, label=sig)
    axes[3].set_ylabel("speed [rpm]")
    axes[3].legend(loc="lower right")
    ts, modes = dec.series("CLUTCH_STATUS", "EcuMode", clock)
    _mode_axis(axes[4], ts, modes)
    axes[-1].set_xlabel(f"{'simulation' if clock == 'sim_time_s' else 'log'} time [s]")
    fig.tight_layout()
    target = Path(out) if out else Path(log).with_suffix(".png")
    fig.savefig(target, dpi=90)
    plt.close(fig)
    return target
