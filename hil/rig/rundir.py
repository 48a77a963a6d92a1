"""What a run leaves in its ``--out`` folder, beside the logs the rig wrote there."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from hil.analysis.decode import decode_log, write_csv
from hil.analysis.mdf import add_decoded_signals
from hil.rig.mil import run_open_loop
from hil.rig.result import RunResult
from hil.spec import RunSpec

__all__ = ["write_run_dir"]


def write_run_dir(out_dir: Path, spec: RunSpec, res: RunResult,
                   result: dict[str, Any]) -> None:
    """``trace.npz``, ``open_loop.npz`` (the same scenario without control), ``kpis.json``
    (``result``), ``decoded.csv`` of ``run.blf`` when the run was on a bus (and its decoded
    signals added to ``run.mf4`` if the run wrote one), ``plot.png`` and ``report.html`` (the
    interactive report: :mod:`hil.analysis.report_html`)."""
    np.savez(out_dir / "trace.npz", **res.trace.series)  # type: ignore[arg-type]
    options: dict[str, Any] = dict(spec.model_options)
    open_loop = run_open_loop(spec.scenario, **options)
    np.savez(out_dir / "open_loop.npz", **open_loop.series)  # type: ignore[arg-type]
    (out_dir / "kpis.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    if res.on_bus:
        decoded = decode_log(out_dir / "run.blf")
        write_csv(decoded, out_dir / "decoded.csv")
        if (out_dir / "run.mf4").exists():
            add_decoded_signals(out_dir / "run.mf4", decoded=decoded)
    from hil.analysis.plot import plot_run_dir  # matplotlib: only when a plot is asked for

    plot_run_dir(out_dir)
    from hil.analysis.report_html import write_report  # Bokeh: likewise

    write_report(out_dir)
