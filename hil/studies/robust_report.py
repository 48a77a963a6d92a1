"""The robustness benchmark's page: the targets met or missed, the worst case per KPI with
the command that replays it, every case's KPIs, and a heat-map per KPI (matplotlib)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from hil.analysis.html_index import write_index
from hil.studies.miss_bounds import classify, counts
from hil.studies.provenance import header
from hil.studies.robust import GEARS, KPIS, LIMITS, PERTURBATIONS, SCENARIOS

__all__ = ["fmt_miss", "write_report"]


def _fmt(value: float | None) -> str:
    return "never" if value is None else f"{value:.3g}"


def fmt_miss(value: float | None, limit: float) -> str:
    """A missed value with the digits that tell it from its target (5.0003 over 5, not 5),
    7 at most."""
    text, digits = _fmt(value), 4
    while value is not None and digits < 8 and float(text) == limit:
        text, digits = f"{value:.{digits}g}", digits + 1
    return text


def write_report(out: Path, summary: dict[str, Any], command: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "robust.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    _heatmap(out / "heatmap.png", summary)
    misses = summary["misses"]
    lines = header(f"Robustness benchmark (matrix version {summary['matrix_version']})",
                   command)
    lines += [f"{len(summary['cases'])} cases: scenarios {', '.join(SCENARIOS)}; gears "
              f"{', '.join(map(str, GEARS))}; perturbations {', '.join(PERTURBATIONS)} "
              "(`hil/studies/robust.py` says what each is and why). In-process loop, the "
              "compiled plant.", "", "## Targets", "",
              "| KPI | target | cases | misses | worst miss |", "|---|---|---|---|---|"]
    for lim in LIMITS:
        mine = [m for m in misses if m["kpi"] == lim.kpi and m["what"] == lim.why]
        bound = f"<= {lim.worst:g}" + (f" (nominal <= {lim.nominal:g})"
                                       if lim.nominal is not None else "")
        where = ", ".join([*lim.scenarios, *lim.perturbations]) or "all"
        top = max(mine, key=lambda m: float("inf") if m["value"] is None else m["value"],
                  default=None)
        lines.append(f"| {lim.why} (`{lim.kpi}`) | {bound} | {where} | {len(mine)} | "
                     + (f"{_fmt(top['value'])} in {top['case']} |" if top else "- |"))
    lines += ["", "## The worst case per KPI", "", "| KPI | worst | case | replay |",
              "|---|---|---|---|"]
    for kpi, w in summary["worst"].items():
        lines.append(f"| `{kpi}` | {_fmt(w['value'])} | {w['case']} | `{w['replay']}` |")
    lines += _bounds_section(summary)
    lines += _oracle_section(summary.get("release_oracle", []))
    lines += _floor_section(summary.get("hump_floor", []))
    lines += ["", "![heat-map](heatmap.png)", "", "## Every case", "",
              "| case | " + " | ".join(f"`{k}`" for k in KPIS) + " |",
              "|---|" + "---|" * len(KPIS)]
    for row in summary["cases"]:
        lines.append(f"| {row['case']} | " + " | ".join(_fmt(row[k]) for k in KPIS) + " |")
    (out / "README.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    write_index(out, "Robustness benchmark")


def _bounds_section(summary: dict[str, Any]) -> list[str]:
    """Every miss against its bound (hil/studies/miss_bounds.py)."""
    if not summary["misses"] or "hump_floor" not in summary:
        return []
    rows = classify(summary)
    n = counts(rows)
    lines = ["", "## The misses against their bounds", "",
             f"{n['out_of_reach']} of the {n['misses']} misses are out of reach of their "
             f"bound: the bound itself misses the target. {n['controller']} are the "
             "controller's: no bound, or one that meets the target. The hump's bound is the "
             "floor of the ECU's slip by the ECU's own relock: it takes both as given, and a "
             "smaller slip (a larger first peak) or a later relock (a perturbed case may "
             "take 2.5 s) could do better. The slow tip-out's is the sampled release "
             "oracle: the actuator's fastest release from a clamp 2 % above the engine "
             "torque's capacity, started at the first task period whose inputs show the "
             "moved pedal, its first peak for the first peak and the overshoot, its hump for "
             "the hump. It races for the first peak, so it is not a proven floor, and the "
             "ECU beats it in places (the two sections below; "
             "`hil/studies/miss_bounds.py`).", "",
             "| KPI | case | value | target | bound | value minus bound | bound from | "
             "out of reach |", "|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["kpi"], not r["out_of_reach"], r["case"])):
        bound, gap = ("-", "-") if r["bound"] is None or r["value"] is None else (
            f"{r['bound']:.2f}", f"{r['value'] - r['bound']:+.2f}")
        lines.append(f"| `{r['kpi']}` | {r['case']} | {fmt_miss(r['value'], r['limit'])} | "
                     f"{r['limit']:g} | {bound} | {gap} | {r['bound_from']} | "
                     f"{'yes' if r['out_of_reach'] else 'no'} |")
    return lines


def _oracle_section(rows: list[dict[str, Any]]) -> list[str]:
    """The slow-actuator tip-outs against the release oracle (hil/studies/release_bound.py)."""
    if not rows:
        return []
    lines = ["", "## Slow actuators on a tip-out: the ECU against a release oracle", "",
             "The engine torque falls 80 N m in 0.1 s; a first-order actuator of lag tau "
             "lowers a capacity C at most at C/tau, so once the torque falls faster than "
             "that the clutch locks and the rest of the fall reaches the wheels. The oracle "
             "knows the plant, holds the clamp 2 % above the engine torque's capacity before "
             "the event and drives the actuator at its fastest from the instant the pedal "
             "moves (`hil/studies/release_bound.py`): no detection, no margin, no delay. Its "
             "first peak is what the actuator leaves to any fast release (it is not a proven "
             "floor: the ECU matches it within 0.1 point in places). No ECU sees the pedal "
             "before it samples it: the sampled oracle is the same but starts at the first "
             "task period whose inputs show the moved pedal (the period's sampling and the "
             "case's delay), and is the bound the misses are held to; its hump is what its "
             "first peak leaves past 0.5 s (the shaft's swing through the backlash gap). The "
             "blind oracle holds, before the event, the clamp an "
             "ECU that does not know the friction must hold (a clutch 15 % weaker than "
             "calibrated kept locked on the engine torque). Given the ECU's handicaps, the "
             "oracle starts its release when the ECU detected the tip-out "
             "from the ECU's idle clamp "
             "(x the capacity the engine torque needs): an ECU at or below it loses nothing "
             "beyond them.", "",
             "| case | ECU first peak % | oracle first peak % | oracle locked for ms | "
             "ECU minus oracle, points | blind oracle first peak % | ECU detects after ms | "
             "ECU idle clamp x | oracle given both, first peak % | sampled oracle first "
             "peak % | ECU hump % | sampled oracle hump % |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ecu, oracle = r["shipped_shunt_pct"], r["oracle_shunt_pct"]
        gap = "-" if ecu is None else f"{ecu - oracle:+.1f}"
        locked = r["oracle_locked_s"]
        late = ((f"{r['detect_s'] * 1e3:.0f} | {r['idle_factor']:.2f} | "
                 f"{r['handicapped_oracle_shunt_pct']:.3g}") if "detect_s" in r else "- | - | -")
        lines.append(f"| {r['case']} | {_fmt(ecu)} | {oracle:.3g} | "
                     f"{'never slipped' if locked is None else f'{locked * 1e3:.0f}'} | {gap} | "
                     f"{r['blind_oracle_shunt_pct']:.3g} | {late} | "
                     f"{r['sampled_oracle_shunt_pct']:.3g} | {_fmt(r['shipped_hump_pct'])} | "
                     f"{r['sampled_oracle_hump_pct']:.3g} |")
    return lines


def _floor_section(rows: list[dict[str, Any]]) -> list[str]:
    """The nominal tip-ins' humps, and the missed ones', against the least hump a closing of
    their slip could give (hil/studies/hump_floor.py)."""
    if not rows:
        return []
    lines = ["", "## Re-engagement humps against the floor of their slip", "",
             "The slip's momentum If x w_max is spent as clutch torque above the locked "
             "torque before the relock, and the car feels it as the hump. The floor is the "
             "least hump that spends it before the nominal relock target: a constant excess "
             "from the slip's peak to the 1.5 s relock "
             "(`hil/studies/hump_floor.py`; an estimate, the torque's share taken as the "
             "acceleration's). A floor above the 5 % target: no closing of that slip meets "
             "both; below it, the gap is the closing's shape. The floor by its relock "
             "spends it by when the ECU relocked instead. The nominal tip-ins, then every "
             "tip-in that misses the hump.", "",
             "| case | hump % | floor % | floor by its relock % | largest slip rad/s at s | "
             "relock s |", "|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: not r.get("nominal", True)):
        own = r.get("floor_at_relock_pct")
        lines.append(f"| {r['case']} | {_fmt(r['hump_pct'])} | {r['floor_pct']:.3g} | "
                     f"{'-' if own is None else f'{own:.3g}'} | "
                     f"{r['slip_max_rad_s']:.3g} at {r['t_max_s']:.2f} | "
                     f"{_fmt(r['relock_s'])} |")
    return lines


def _limit_of(kpi: str) -> float | None:
    for lim in LIMITS:
        if lim.kpi == kpi and not lim.scenarios and not lim.perturbations:
            return lim.worst
    return None


def _heatmap(path: Path, summary: dict[str, Any]) -> None:
    """One panel per KPI: scenario/gear x perturbation, coloured by value over its limit
    (green below 1, red at 2 and beyond; a KPI without a matrix-wide limit is scaled to its
    largest value)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [f"{s}/g{g}" for s in SCENARIOS for g in GEARS]
    cols = list(PERTURBATIONS)
    fig, axes = plt.subplots(2, (len(KPIS) + 1) // 2, figsize=(22, 11), sharey=True)
    for ax, kpi in zip(axes.flat, KPIS, strict=False):
        grid = np.full((len(rows), len(cols)), np.nan)
        for row in summary["cases"]:
            value = row[kpi]
            if value is None:
                value = np.inf if kpi == "relock_s" else np.nan
            grid[rows.index(f"{row['scenario']}/g{row['gear']}"),
                 cols.index(row["perturbation"])] = value
        limit = _limit_of(kpi) or (np.nanmax(grid[np.isfinite(grid)]) if
                                  np.isfinite(grid).any() else 1.0) or 1.0
        ratio = np.where(np.isinf(grid), 2.0, grid / limit)
        ax.imshow(np.clip(ratio, 0.0, 2.0), cmap="RdYlGn_r", vmin=0.0, vmax=2.0,
                  aspect="auto")
        ax.set_title(f"{kpi}" + (f" (limit {limit:g})" if _limit_of(kpi) else " (of max)"),
                     fontsize=9)
        ax.set_xticks(range(len(cols)), cols, rotation=90, fontsize=7)
        ax.set_yticks(range(len(rows)), rows, fontsize=7)
    for ax in list(axes.flat)[len(KPIS):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
