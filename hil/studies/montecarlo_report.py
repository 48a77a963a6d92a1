"""The Monte Carlo study's page: its tables, JSON and figures (matplotlib, headless)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from hil.analysis.html_index import write_index
from hil.studies.montecarlo import drawn
from hil.studies.provenance import header
from hil.studies.sweep import Case

__all__ = ["write_report"]


def write_report(out: Path, summary: dict[str, Any], cases: list[Case],
                 results: list[dict[str, Any]]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "montecarlo.json").write_text(json.dumps(summary, indent=2) + "\n",
                                         encoding="utf-8")
    _figures(out, summary, cases, results)
    lines = header(f"Monte Carlo: {summary['scenario']}, {summary['runs']} runs",
                   f"hil montecarlo {summary['scenario']} --n {summary['runs']} "
                   f"--seed {summary['seed']}" + (f" --calibration {summary['calibration']}"
                                                 if summary.get("calibration") else ""))
    which = (f"the calibration in `{summary['calibration']}`" if summary.get("calibration")
             else "the shipped calibration")
    lines += [f"Parameters drawn (the ECU keeps {which}, made for the nominal car):", ""]
    lines += [f"* `{k}`: {d}" for k, d in summary["distributions"].items()]
    lines += ["", "| KPI | p5 | p50 | p95 | p99 | max | most sensitive to (Spearman) |",
              "|---|---|---|---|---|---|---|"]
    for kpi, row in summary["kpis"].items():
        if "p50" not in row:
            lines.append(f"| {kpi} | - | - | - | - | - | - |")
            continue
        sens = (f"{row['most_sensitive_to']} ({row['spearman']:+.2f})"
                if "most_sensitive_to" in row else "-")
        lines.append(f"| {kpi} | " + " | ".join(f"{row[k]:.3g}" for k in
                                                 ("p5", "p50", "p95", "p99", "max"))
                     + f" | {sens} |")
    lines += ["", "| limit | runs beyond | probability | 95 % interval (Wilson) |",
              "|---|---|---|---|"]
    for kpi, lim in summary["limits"].items():
        lo, hi = lim["ci95"]
        lines.append(f"| {kpi} <= {lim['limit']:g} | {lim['exceeded']} | "
                     f"{lim['probability']:.3f} | {lo:.3f} .. {hi:.3f} |")
    lines += ["", "Worst runs by overshoot (replay one with the command beside it):", ""]
    for w in summary["worst"]:
        lines.append(f"* run {w['run']}: overshoot {w['overshoot_pct']} %, relock "
                     f"{w['relock_s']} s: `{w['replay']}`")
    lines += ["", "![KPI distributions](distributions.png)", "",
              "![KPI against its most influential parameter](sensitivity.png)", ""]
    (out / "README.md").write_text("\n".join(lines), encoding="utf-8")
    write_index(out, "Monte Carlo")


def _figures(out: Path, summary: dict[str, Any], cases: list[Case],
             results: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kpis = list(summary["kpis"])
    fig, axes = plt.subplots(1, len(kpis), figsize=(3.2 * len(kpis), 2.8))
    for ax, kpi in zip(axes, kpis, strict=True):
        v = np.sort([r[kpi] for r in results if r.get(kpi) is not None])
        if v.size:
            ax.plot(v, np.arange(1, v.size + 1) / v.size)
        if kpi in summary["limits"]:
            ax.axvline(summary["limits"][kpi]["limit"], color="r", ls="--", lw=1)
        ax.set_xlabel(kpi)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fraction of runs (CDF)")
    fig.tight_layout()
    fig.savefig(out / "distributions.png", dpi=80)
    plt.close(fig)
    fig, axes = plt.subplots(1, len(kpis), figsize=(3.2 * len(kpis), 2.8))
    for ax, kpi in zip(axes, kpis, strict=True):
        name = summary["kpis"][kpi].get("most_sensitive_to")
        if name is None:
            continue
        x = [drawn(c)[name] for c in cases]
        y = [np.nan if r.get(kpi) is None else r[kpi] for r in results]
        ax.plot(x, y, ".", ms=3)
        ax.set_xlabel(name)
        ax.set_ylabel(kpi)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "sensitivity.png", dpi=80)
    plt.close(fig)
