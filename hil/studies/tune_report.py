"""The tuner's page: the trade-off between shunt and clutch wear over every candidate it
tried, with the paper's calibration, the untuned feed-forward law and the tuned one on it, and
each on the training cases and on the held-out cases."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ecu.calibration import Calibration
from hil.analysis.html_index import write_index
from hil.params import build_calibration
from hil.studies import robust, tune
from hil.studies.engine import ClusterSpec
from hil.studies.provenance import header
from hil.studies.tune_fleet import (
    FLEET_SCENARIOS,
    FLEET_WEIGHT,
    by_scenario,
    fleet_score,
    fleet_shares,
    run_with_cars,
)

__all__ = ["compare", "write_report"]


def compare(cals: dict[str, Calibration], cluster: ClusterSpec | None = None,
            fleets: dict[str, tuple[int, int]] | None = None) -> dict[str, dict[str, Any]]:
    """Each calibration on the training and the held-out cases: misses, worst shunt, mean
    slip energy, worst relock, and (``fleets``: a part's (seed, cars)) the share of its cars
    over each target; one Dask study per calibration."""
    parts = {"training": tune.training_cases(), "held-out": tune.held_out_cases()}
    selected = [c for cases in parts.values() for c in cases]
    out: dict[str, dict[str, Any]] = {}
    for name, cal in cals.items():
        draws = fleets or {}
        ran, car_runs = run_with_cars(selected, list(draws.values()), cal.to_json(), cluster)
        results = {c.label: k for c, k in ran}
        cars = dict(zip(draws, car_runs, strict=True))
        row: dict[str, Any] = {}
        for part, cases in parts.items():
            mine = [(c, results[c.label]) for c in cases]
            worst = robust.worst(mine)
            row[part] = {"cases": len(mine), "misses": len(robust.violations(mine)),
                         "score": tune.score(mine),
                         "worst_shunt_pct": worst["shunt_pct"][1],
                         "worst_relock_s": worst["relock_s"][1],
                         "mean_slip_energy_j": float(np.mean(
                             [k.get("slip_energy_j") or 0.0 for _, k in mine]))}
            fleet = cars.get(part, [])
            row[part] |= {"cars": len(fleet), "cars_score": fleet_score(fleet),
                          "car_shares": {s: fleet_shares(k)
                                         for s, k in by_scenario(fleet).items()}}
        out[name] = row
    return out


def _fleet_sentence(fleets: dict[str, tuple[int, int]] | None) -> str:
    train = (fleets or {}).get("training", (0, 0))
    held = (fleets or {}).get("held-out", (0, 0))
    if not train[1]:
        return ""
    drives = ", ".join(f"{round(train[1] * share)} {s}" for s, share in FLEET_SCENARIOS.items())
    studies = " and ".join(f"the first {round(held[1] * share)} of `hil montecarlo {s} "
                           f"--seed {held[0]}`" for s, share in FLEET_SCENARIOS.items())
    return (f", and on cars drawn over the tolerances `hil montecarlo` studies ({drives}; "
            f"seed {train[0]}; `hil/studies/tune_fleet.py`: every car held to the matrix's "
            f"worst-case targets, each scenario's cars weighing {FLEET_WEIGHT:g} cases); the "
            f"held-out cars are {studies}")


def _fmt(v: float | None) -> str:
    return "never" if v is None else f"{v:.3g}"


def write_report(out: Path, best: Calibration, evaluated: list[dict[str, Any]],
                 cluster: ClusterSpec | None, command: str, written: str = "",
                 fleets: dict[str, tuple[int, int]] | None = None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    cals = {"the paper's law (law=paper)": build_calibration({"law": "paper"}),
            "shipped (feed-forward law)": build_calibration({}),
            "this search's best": best}
    table = compare(cals, cluster, fleets)
    (out / "tune.json").write_text(json.dumps({"comparison": table, "candidates": evaluated},
                                              indent=2) + "\n", encoding="utf-8")
    _pareto(out / "pareto.png", evaluated, table)
    lines = header("Calibration by optimisation", command)
    lines += [f"Differential evolution (scipy) over {len(tune.PARAMETERS)} values of the "
              "feed-forward law, then a compass search from its best (one value up or down "
              f"at a time, the step halved when none wins), {len(evaluated)} candidates in "
              "all, each scored on the "
              f"{len(tune.training_cases())} training cases (`hil/studies/tune.py`: "
              "scenarios " + ", ".join(tune.TRAINING[0]) + "; perturbations "
              + ", ".join(tune.TRAINING[1]) + "; every gear)" + _fleet_sentence(fleets)
              + f". The {len(tune.held_out_cases())} held-out cases"
              + (" and cars" if (fleets or {}).get("held-out", (0, 0))[1] else "")
              + " were never scored during the search. The search scores each"
              " candidate as it would ship (the base's clamp-force servo on; its gate shuts it"
              " for a fast actuator) and starts from the base calibration's values, so its"
              " best is never worse on the training cases than the base.", "",
              "| calibration | part | cases | misses | score | worst shunt % | worst relock s "
              "| mean slip energy J | cars | cars over the first-peak / hump target | cars' "
              "score |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, row in table.items():
        for part, r in row.items():
            over = "; ".join(f"{s} {100 * sh['shunt_pct']:.1f} / {100 * sh['hump_pct']:.1f} %"
                             for s, sh in r["car_shares"].items()) or "-"
            lines.append(f"| {name} | {part} | {r['cases']} | {r['misses']} | "
                         f"{r['score']:.4g} | {_fmt(r['worst_shunt_pct'])} | "
                         f"{_fmt(r['worst_relock_s'])} | {r['mean_slip_energy_j']:.0f} | "
                         f"{r['cars']} | {over} | {r['cars_score']:.4g} |")
    if written:
        lines += ["", f"Written to `--out`: {written}. (The search starts from the shipped "
                  "values; its best ships only if it also beats them on the held-out cases "
                  "and cars together, and is worse on neither.)"]
    lines += ["", "The search's best values:", ""]
    x = evaluated[int(np.argmin([r["score"] for r in evaluated]))]["x"]
    lines += [f"* `{k.name}` = {v:.4g} {k.unit} ({k.why}; searched {k.low:g} to {k.high:g})"
              for k, v in zip(tune.PARAMETERS, x, strict=True)]
    lines += ["", "![trade-off](pareto.png)", ""]
    (out / "README.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    write_index(out, "Calibration by optimisation")


def _pareto(path: Path, evaluated: list[dict[str, Any]], table: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shunt = np.array([r["worst_shunt_pct"] or 0.0 for r in evaluated])
    wear = np.array([r["mean_slip_energy_j"] for r in evaluated])
    order = np.argsort(shunt)
    front = [i for k, i in enumerate(order) if wear[i] <= wear[order[:k + 1]].min()]
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.scatter(shunt, wear, s=8, alpha=0.4, label="candidates")
    ax.plot(shunt[front], wear[front], "k-", lw=1, label="trade-off front")
    for name, row in table.items():
        r = row["training"]
        ax.scatter([r["worst_shunt_pct"] or 0.0], [r["mean_slip_energy_j"]], s=60,
                   marker="*", label=name)
    ax.set_xlabel("worst first-peak shunt over the training cases, %")
    ax.set_ylabel("mean slip energy over the training cases, J")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
