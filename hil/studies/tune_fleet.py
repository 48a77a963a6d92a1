"""The fleet's view for ``hil tune``: cars drawn over the tolerances ``hil montecarlo``
studies (every one at once, as a real car has them), each held to the robustness matrix's
worst-case targets.

Why: the matrix moves one tolerance at a time (and two worst corners). Tuned on it alone, the
search cut the micro-slip target, and the matrix's misses went 42 -> 35 while the cars over
the first-peak target went 4.7 -> 11.9 % (``hil montecarlo tip-in --n 10000``): a clutch
stronger than calibrated in a light car on a downhill grade behind a slow input is a car the
matrix never builds. The search scores a fixed draw of training cars; :func:`winner` in
:mod:`hil.studies.tune` checks a disjoint one, the first cars of the documented studies.

The cars drive the tip-in and, half as many, the tip-in across the backlash: scored on the
tip-in alone, the search cut the tip-in cars over a target (first peak 4.0 -> 3.2 %) and
took the backlash cars over the hump's from 31 to 69 % (``hil montecarlo tip-in-backlash
--n 3000``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from hil.studies import robust
from hil.studies.engine import ClusterSpec
from hil.studies.montecarlo import DEFAULT_DISTRIBUTIONS, draw_cases
from hil.studies.sweep import Case, run_cases

__all__ = ["FLEET_LIMITS", "FLEET_SCENARIOS", "FLEET_WEIGHT", "HELD_OUT_FLEET",
           "TRAINING_FLEET", "by_scenario", "fleet_cases", "fleet_score", "fleet_shares",
           "run_with_cars"]

#: the shipped scenarios the fleet drives (1st gear, where the first peak and the hump are
#: largest), each with its share of a draw's cars: the paper's tip-in, and the tip-in across
#: the backlash half as often (its hump's floor is over the target: a 0.5 share tells a
#: change of the cars over it, 31 against 69 %, at a quarter of a candidate's cost)
FLEET_SCENARIOS: dict[str, float] = {"tip-in": 1.0, "tip-in-backlash": 0.5}
#: (seed, cars) the search scores: its own seed, never a study's; 120 cars tell 4.7 % from
#: 11.9 % over a limit (6 against 14 cars) at a quarter of a candidate's cost
TRAINING_FLEET = (1001, 120)
#: (seed, cars) the winner is checked on: the first 1000 cars of ``hil montecarlo tip-in
#: --seed 1`` (in them the two defaults above read 4.5 and 10.4 %), and the first 500 of
#: ``hil montecarlo tip-in-backlash --seed 1``
HELD_OUT_FLEET = (1, 1000)
#: the matrix's targets that hold for every case (hil/studies/robust.py: not one scenario's
#: or one perturbation's), at their worst-case values
FLEET_LIMITS: tuple[robust.Limit, ...] = tuple(
    lim for lim in robust.LIMITS if not lim.scenarios and not lim.perturbations)
#: each scenario's cars weigh as much as the whole matrix: a share of them over a target
#: counts as that share of the matrix's cases missing it (with 100, 1 % of the fleet as one
#: corner miss, the matrix's 42 -> 35 still outweighed the fleet's 4.7 -> 11.9 %)
FLEET_WEIGHT = float(len(robust.cases()))


def fleet_cases(draw: tuple[int, int], calibration_json: str) -> list[Case]:
    """The cars of ``draw`` (seed, count): each scenario's share of the count (the first
    cars of ``hil montecarlo SCENARIO --seed SEED``), each with the ECU calibrated by
    ``calibration_json``."""
    seed, n = draw
    return [c for scenario, share in FLEET_SCENARIOS.items()
            for c in draw_cases(scenario, int(round(n * share)), seed, DEFAULT_DISTRIBUTIONS,
                                calibration_json)]


def run_with_cars(matrix: Sequence[robust.RobustCase], draws: Sequence[tuple[int, int]],
                  calibration_json: str, cluster: ClusterSpec | None = None
                  ) -> tuple[list[tuple[robust.RobustCase, dict[str, Any]]],
                             list[list[dict[str, Any]]]]:
    """``matrix``'s cases and the cars of each of ``draws`` in one Dask study: the cases with
    their KPIs, and each draw's cars' KPIs."""
    cars = [fleet_cases(draw, calibration_json) for draw in draws]
    out = run_cases([c.case(calibration_json) for c in matrix] + [c for d in cars for c in d],
                    cluster=cluster)
    results, rest = list(zip(matrix, out[:len(matrix)], strict=True)), out[len(matrix):]
    per_draw = []
    for d in cars:
        per_draw.append(rest[:len(d)])
        rest = rest[len(d):]
    return results, per_draw


def _misses(kpis: dict[str, Any]) -> list[tuple[robust.Limit, float | None]]:
    return [(lim, kpis.get(lim.kpi)) for lim in FLEET_LIMITS
            if lim.missed(kpis.get(lim.kpi), lim.worst)]


def by_scenario(results: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """The cars' KPIs by the scenario they drove, in :data:`FLEET_SCENARIOS`' order."""
    out: dict[str, list[dict[str, Any]]] = {s: [] for s in FLEET_SCENARIOS}
    for kpis in results:
        out.setdefault(kpis.get("scenario", ""), []).append(kpis)
    return {s: cars for s, cars in out.items() if cars}


def fleet_score(results: Sequence[dict[str, Any]]) -> float:
    """For each scenario driven, :data:`FLEET_WEIGHT` times the mean over its cars of their
    missed targets, each counted as the matrix's score counts a miss (1 plus its squared
    excess, at most 1)."""
    return sum(FLEET_WEIGHT * sum(robust.miss_cost(value, lim.worst) for kpis in cars
                                  for lim, value in _misses(kpis)) / len(cars)
               for cars in by_scenario(results).values())


def fleet_shares(results: Sequence[dict[str, Any]]) -> dict[str, float]:
    """The share of the cars over each target (a KPI's name: the fraction)."""
    n = max(len(results), 1)
    return {lim.kpi: sum(1 for k in results if any(m is lim for m, _ in _misses(k))) / n
            for lim in FLEET_LIMITS}
