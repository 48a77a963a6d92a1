"""``hil montecarlo``: the closed loop over the tolerances a real car has, on Dask.

Each run draws the plant's parameters (the car differs from the one the ECU was calibrated
for; the ECU keeps its nominal calibration) from stated distributions. The draw of run ``i``
comes from a generator seeded with ``(seed, i)``: the same study gives the same runs whatever
runs them, on one worker or a cluster, in one go or resumed. Reported: KPI percentiles, the
probability of exceeding each KPI limit with its 95 % Wilson interval, the worst runs with
their parameters (replayable with ``hil run --mil``), each KPI's most influential parameter
(Spearman rank correlation) and the figures.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil.errors import UsageError
from hil.params import KNOWN, build_calibration
from hil.studies.engine import ClusterSpec, Progress, run_study
from hil.studies.robust import LIMITS as MATRIX_LIMITS
from hil.studies.sweep import Case, run_case

__all__ = ["DEFAULT_DISTRIBUTIONS", "KPI_LIMITS", "Distribution", "draw_cases", "drawn",
           "parse_distribution", "run_montecarlo", "summarise"]


@dataclass(frozen=True)
class Distribution:
    """``uniform(a, b)``, ``normal(mean, sd)`` (clipped to the parameter's range),
    ``choice(v1, v2, ...)`` or ``fixed(v)``."""

    kind: str
    args: tuple[float, ...]

    def draw(self, rng: np.random.Generator) -> float:
        if self.kind == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        if self.kind == "normal":
            return float(rng.normal(self.args[0], self.args[1]))
        if self.kind == "choice":
            return float(self.args[int(rng.integers(len(self.args)))])
        return self.args[0]

    def __str__(self) -> str:
        return f"{self.kind}({', '.join(f'{a:g}' for a in self.args)})"


#: the tolerances of a real car around the paper's nominal Jetta (ECU calibrated for nominal)
DEFAULT_DISTRIBUTIONS: dict[str, Distribution] = {
    # curb (the paper's 1400 kg) to gross: + five 75 kg occupants and 75 kg of luggage
    "mass_kg": Distribution("uniform", (1400.0, 1850.0)),
    # +-15 %: new against bedded-in facings and their temperature range
    "mu_scale": Distribution("uniform", (0.85, 1.15)),
    # an ideal actuator to the paper's slow one (its Figure 14, T = 0.1 s)
    "actuator_tau_s": Distribution("uniform", (0.0, 0.1)),
    # +-5 % road gradient (0.05 rad), a usual urban and motorway range
    "grade_rad": Distribution("uniform", (-0.05, 0.05)),
    # +-20 % slip stiffness: tyre make, wear, pressure and temperature
    "tyre_stiffness_scale": Distribution("uniform", (0.8, 1.2)),
    # 0 to one ECU period of sensing and transport delay, in whole 1 ms plant steps
    "input_delay_s": Distribution("choice", tuple(k * 1e-3 for k in range(11))),
}

#: the limits a run must keep; why each, in the comment
KPI_LIMITS: dict[str, float] = {
    # twice the paper's controlled tip-in (its Figure 9: under 10 %): a shuffle drivers feel
    "overshoot_pct": 20.0,
    # the bound every nominal scenario keeps (tests/hil/rig/test_closed_loop.py)
    "relock_s": 3.5,
    # 1 kJ: a tenth of a hill start's heat into the clutch per anti-shuffle event
    "slip_energy_j": 1000.0,
    # the robustness matrix's worst-case targets (hil/studies/robust.py): the first peak's
    # shunt, and the re-engagement hump (the kick a driver feels while the clutch closes)
    "shunt_pct": next(lim.worst for lim in MATRIX_LIMITS if lim.kpi == "shunt_pct"),
    "hump_pct": next(lim.worst for lim in MATRIX_LIMITS if lim.kpi == "hump_pct"),
}
KPIS = ("overshoot_pct", "shunt_pct", "hump_pct", "settling_s", "slip_area_rad",
        "slip_energy_j", "relock_s")

_DIST = re.compile(r"^\s*(uniform|normal|choice|fixed)\s*\(([^)]*)\)\s*$")


def parse_distribution(item: str) -> tuple[str, Distribution]:
    """``NAME=uniform(a,b)`` (or normal/choice/fixed); one clear error otherwise."""
    name, sep, text = item.partition("=")
    if not sep or name not in KNOWN or KNOWN[name].kind is not float:
        numeric = ", ".join(n for n, p in KNOWN.items() if p.kind is float)
        raise UsageError(f"--dist {item!r}: expected NAME=DIST with NAME one of {numeric}")
    m = _DIST.match(text)
    try:
        args = tuple(float(a) for a in m.group(2).split(",")) if m else ()
    except ValueError:
        args = ()
    want = {"uniform": 2, "normal": 2, "fixed": 1}
    if not m or not args or (m.group(1) in want and len(args) != want[m.group(1)]):
        raise UsageError(f"--dist {item!r}: expected uniform(a, b), normal(mean, sd), "
                         "choice(v1, v2, ...) or fixed(v)")
    param = KNOWN[name]
    bounds = list(args) if m.group(1) != "normal" else [args[0]]
    for v in bounds:
        if param.low is not None and param.high is not None and \
                not param.low <= v <= param.high:
            raise UsageError(f"--dist {item!r}: {v:g} outside {name}'s range "
                             f"{param.low:g}..{param.high:g}")
    return name, Distribution(m.group(1), args)


def draw_cases(scenario: str, n: int, seed: int, dists: dict[str, Distribution],
               calibration_json: str = "") -> list[Case]:
    """Run ``i``'s parameters from a generator seeded with ``(seed, i)``; every run with the
    calibration ``calibration_json`` ("" the shipped one)."""
    cases = []
    for i in range(n):
        rng = np.random.default_rng([seed, i])
        params = []
        for name in sorted(dists):
            value = dists[name].draw(rng)
            p = KNOWN[name]
            if p.low is not None and p.high is not None:
                value = min(max(value, p.low), p.high)
            if name == "input_delay_s":
                value = round(value * 1000.0) / 1000.0  # whole plant steps
            params.append(f"{name}={value!r}")
        cases.append(Case(scenario, tuple(params), label=f"run {i}",
                          calibration=calibration_json))
    return cases


def drawn(case: Case) -> dict[str, float]:
    """A run's drawn parameter values (its ``NAME=VALUE`` items)."""
    return {name: float(value) for name, _, value in (p.partition("=") for p in case.params)}


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k/n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _values(results: list[dict[str, Any]], kpi: str) -> np.ndarray:
    return np.array([np.nan if r.get(kpi) is None else float(r[kpi]) for r in results])


def summarise(cases: list[Case], results: list[dict[str, Any]], worst: int = 5
              ) -> dict[str, Any]:
    """Percentiles, exceedance probabilities, the worst runs and the sensitivities."""
    from scipy.stats import spearmanr

    params = {name: np.array([drawn(c)[name] for c in cases])
              for name in (drawn(cases[0]) if cases else {})}
    out: dict[str, Any] = {"runs": len(results), "kpis": {}, "limits": {}}
    for kpi in KPIS:
        v = _values(results, kpi)
        ok = v[~np.isnan(v)]
        row: dict[str, Any] = {"missing": int(np.isnan(v).sum())}
        if ok.size:
            row |= {f"p{q}": float(np.percentile(ok, q)) for q in (5, 50, 95, 99)}
            row["max"] = float(ok.max())
            rho = {n: spearmanr(p[~np.isnan(v)], ok).statistic for n, p in params.items()
                   if np.ptp(p) > 0 and np.ptp(ok) > 0}  # constant: no rank correlation
            rho = {n: float(r) for n, r in rho.items() if r == r}
            if rho:
                top = max(rho, key=lambda n: abs(rho[n]))
                row["most_sensitive_to"], row["spearman"] = top, rho[top]
        out["kpis"][kpi] = row
    for kpi, limit in KPI_LIMITS.items():
        v = _values(results, kpi)
        k = int(np.sum(np.isnan(v) | (v > limit)))  # a KPI that never came is a failure
        lo, hi = wilson(k, len(v))
        out["limits"][kpi] = {"limit": limit, "exceeded": k, "probability": k / max(len(v), 1),
                              "ci95": [lo, hi]}
    order = np.argsort(-np.nan_to_num(_values(results, "overshoot_pct"), nan=np.inf))
    out["worst"] = [{"run": int(i), "params": list(cases[i].params),
                     **{k: results[i].get(k) for k in KPIS},
                     "replay": f"hil run {cases[i].scenario} --mil " +
                               " ".join(f"--param {p}" for p in cases[i].params)}
                    for i in order[:worst]]
    return out


def run_montecarlo(scenario: str, n: int, seed: int = 1,
                   dists: dict[str, Distribution] | None = None,
                   cluster: ClusterSpec | None = None, out_dir: str | Path | None = None,
                   progress: Any = None, calibration_file: str = "") -> dict[str, Any]:
    """Draw, run on Dask (streaming to ``out_dir/results.jsonl``, resumable), summarise;
    every car's ECU calibrated by ``calibration_file`` ("" the shipped calibration; named in
    the report's commands)."""
    if n < 1:
        raise UsageError(f"--n {n}: expected a positive number of runs")
    dists = {**DEFAULT_DISTRIBUTIONS, **(dists or {})}
    calibration_json = (build_calibration({}, calibration_file).to_json() if calibration_file
                        else "")
    cases = draw_cases(scenario, n, seed, dists, calibration_json)
    out = Path(out_dir) if out_dir is not None else None
    results = run_study(run_case, cases, cluster or ClusterSpec(),
                        None if out is None else out / "results.jsonl",
                        Progress(n) if progress is None else progress)
    summary = {"scenario": scenario, "seed": seed, "calibration": calibration_file,
               "distributions": {k: str(d) for k, d in sorted(dists.items())},
               **summarise(cases, results)}
    if calibration_file:
        for w in summary["worst"]:
            w["replay"] += f" --calibration {calibration_file}"
    if out is not None:
        from hil.studies.montecarlo_report import write_report

        write_report(out, summary, cases, results)
    return summary
