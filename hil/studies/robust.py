"""The robustness benchmark: a fixed, versioned matrix of closed-loop runs and the limits every
one must meet (``hil robust``).

A case is a scenario (the paper's S1-S3 and two more tip-ins), a gear and a perturbation of
the car or the rig, one at a time or the worst corners together; each runs in the in-process
loop (deterministic: an input delay is modelled there) with the calibration under test. The
matrix is data (:data:`SCENARIOS`, :data:`GEARS`, :data:`PERTURBATIONS`) with a version
(:data:`MATRIX_VERSION`): a change to it is a new version, so figures from two versions are
never compared as if they were the same benchmark.

KPIs (:mod:`hil.analysis.kpi` defines each): the first-peak shunt (Table 3's quantity), the
re-engagement hump, the residual shuffle after 1 s, relock time, slip energy (clutch wear),
lock-up jerk, and overshoot against the run's final value and against the quasi-static value
at the peak. :data:`LIMITS` holds the targets; :func:`violations` says which cases miss which.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.studies.engine import ClusterSpec
from hil.studies.sweep import Case, run_cases

__all__ = ["GEARS", "KPIS", "LIMITS", "MATRIX_VERSION", "PERTURBATIONS", "SCENARIOS", "Limit",
           "RobustCase", "bound_for", "cases", "miss_cost", "replay_command", "run_matrix",
           "summary", "violations", "worst"]

#: bump when a scenario, gear or perturbation of the matrix changes
MATRIX_VERSION = 6  # 2: the fast-actuator corner (fast-delay); 3: the hump against the locked
# tail; 4: the hump against the rigid car's acceleration, which does not depend on the tail;
# 5: a first peak is one the acceleration falls from (hil.analysis.kpi: not a plateau's top);
# 6: a tip-in's first-peak window is 0.3 s, the closing after it the hump's

#: every case runs 2.5 s after its event (the paper's runs' length, and the relock limit):
#: longer, a light car in 1st gear reaches the rev limiter and the KPIs measure the fuel cut
DURATION_S = 3.0

#: name -> (shipped scenario, scenario overrides)
SCENARIOS: dict[str, tuple[str, dict[str, float]]] = {
    "S1": ("tip-in", {}),  # paper §5: 10 -> 90 N m, loaded driveline
    "S2": ("tip-in-backlash", {}),  # -10 -> 70 N m from coasting, backlash crossed
    "S3": ("tip-out", {}),  # 90 -> 10 N m
    "T50": ("tip-in", {"torque_to_nm": 50.0}),  # a gentle tip-in: 10 -> 50 N m
    # near full load: 10 -> 130 N m, from 1000 rpm to stay below the rev limiter
    "T130": ("tip-in", {"torque_to_nm": 130.0, "engine_speed_rpm": 1000.0}),
}

#: the gears the plant has ratios for (paper Table 2)
GEARS = (1, 2, 3)

#: name -> model and scenario overrides; why each value in its comment
PERTURBATIONS: dict[str, dict[str, float]] = {
    "nominal": {},
    "lag-50ms": {"actuator_tau_s": 0.05},  # a slow electro-hydraulic actuator
    "lag-100ms": {"actuator_tau_s": 0.10},  # the paper's lag study
    "delay-5ms": {"input_delay_s": 0.005},  # half an ECU period of sensing/transport delay
    "delay-10ms": {"input_delay_s": 0.010},  # one period: the rig's worst sampling age
    # a near-ideal actuator (2 ms) seen through a period of sensing delay: a feedback on the
    # measured clamp force rings here (hil montecarlo found it; docs/ecu.md)
    "fast-delay": {"actuator_tau_s": 0.002, "input_delay_s": 0.010},
    "mu-15%": {"mu_scale": 0.85},  # glazed or hot facings
    "mu+15%": {"mu_scale": 1.15},  # fresh facings
    "curb": {"mass_kg": 1250.0},  # Jetta 1.6 curb mass, driver only
    "gross": {"mass_kg": 1850.0},  # its gross vehicle mass, fully loaded
    "grade-5%": {"grade_rad": -0.05},  # downhill 5 %
    "grade+5%": {"grade_rad": 0.05},  # uphill 5 %
    "tyre-20%": {"tyre_stiffness_scale": 0.8},  # winter or worn tyres
    "tyre+20%": {"tyre_stiffness_scale": 1.2},  # stiff summer tyres
    # the corners together: everything that slows the release and the response, heavy uphill
    "worst-slow": {"actuator_tau_s": 0.10, "input_delay_s": 0.010, "mu_scale": 0.85,
                   "mass_kg": 1850.0, "grade_rad": 0.05},
    # ... and everything that makes the driveline lively: light, grippy, soft tyres, downhill
    "worst-lively": {"actuator_tau_s": 0.10, "input_delay_s": 0.010, "mu_scale": 1.15,
                     "mass_kg": 1250.0, "tyre_stiffness_scale": 0.8, "grade_rad": -0.05},
}


@dataclass(frozen=True)
class Limit:
    """A KPI's target: at most ``worst`` over the cases it applies to (``scenarios`` and
    ``perturbations``; empty = all), and ``nominal`` over the nominal cases."""

    kpi: str
    worst: float
    nominal: float | None = None
    scenarios: tuple[str, ...] = ()
    perturbations: tuple[str, ...] = ()
    why: str = ""
    null_is_miss: bool = False  # (relock: null = never relocked)

    def missed(self, value: float | None, bound: float) -> bool:
        """Whether ``value`` misses ``bound`` (null: the KPI's event did not happen)."""
        return (value is None and self.null_is_miss) or (value is not None and value > bound)


def miss_cost(value: float | None, bound: float) -> float:
    """What the tuner counts for one missed target: 1, plus the squared relative excess at
    most 1 (a null, a case that never relocked: 1)."""
    return 1.0 + (1.0 if value is None else min(1.0, (value / bound - 1.0) ** 2))


#: the targets of the robust controller (issue 15); where one is not met the closing note
#: says why
LIMITS: tuple[Limit, ...] = (
    Limit("shunt_pct", 8.0, 3.0, why="first-peak shunt, % of the step"),
    Limit("hump_pct", 5.0, why="re-engagement hump, % of the step"),
    Limit("relock_s", 2.5, 1.5, why="time to relock, s after the event", null_is_miss=True),
    Limit("lockup_jerk_m_s3", 2.0, why="jerk at lock-up"),
    Limit("overshoot_pct", 5.0, scenarios=("S3",), why="tip-out overshoot"),
    Limit("overshoot_pct", 8.0, scenarios=("S1",), perturbations=("lag-100ms",),
          why="S1 with the paper's 0.1 s actuator lag"),
    Limit("slip_energy_j", 1410.0, scenarios=("S1",), perturbations=("nominal",),
          why="no more clutch wear than the paper's gain programme on S1 today"),
)


@dataclass(frozen=True)
class RobustCase:
    scenario: str  # a SCENARIOS name
    gear: int
    perturbation: str  # a PERTURBATIONS name

    @property
    def label(self) -> str:
        return f"{self.scenario}/g{self.gear}/{self.perturbation}"

    def params(self) -> tuple[str, ...]:
        """The ``--param`` items that make this case from its shipped scenario."""
        _, scen = SCENARIOS[self.scenario]
        values = {"duration_s": DURATION_S, **scen, "gear": self.gear,
                  **PERTURBATIONS[self.perturbation]}
        return tuple(f"{k}={v:g}" for k, v in values.items())

    def case(self, calibration_json: str = "") -> Case:
        """The sweep case that runs it (``calibration_json``: a whole calibration; "" the
        default one)."""
        return Case(SCENARIOS[self.scenario][0], self.params(), label=self.label,
                    calibration=calibration_json)


def cases(scenarios: Sequence[str] | None = None, gears: Sequence[int] | None = None,
          perturbations: Sequence[str] | None = None) -> list[RobustCase]:
    """The matrix (or the part of it named), in a fixed order."""
    return [RobustCase(s, g, p) for s in scenarios or SCENARIOS for g in gears or GEARS
            for p in perturbations or PERTURBATIONS]


def replay_command(case: RobustCase, calibration: str | None = None,
                   ecu_params: Sequence[str] = ()) -> str:
    """The ``hil run`` command that replays ``case`` (with the calibration file or the ECU
    ``--param`` items the benchmark ran with)."""
    cal = f" --calibration {calibration}" if calibration else ""
    items = " ".join(f"--param {p}" for p in (*case.params(), *ecu_params))
    return f"hil run {SCENARIOS[case.scenario][0]} --mil {items}{cal}"


def _applies(limit: Limit, case: RobustCase) -> bool:
    return ((not limit.scenarios or case.scenario in limit.scenarios)
            and (not limit.perturbations or case.perturbation in limit.perturbations))


def bound_for(limit: Limit, case: RobustCase) -> float:
    """The value ``case`` must stay at or below: the nominal target on the nominal car."""
    return limit.nominal if (limit.nominal is not None
                             and case.perturbation == "nominal") else limit.worst


def violations(results: Sequence[tuple[RobustCase, dict[str, Any]]]
               ) -> list[tuple[Limit, RobustCase, float | None]]:
    """Every (limit, case, value) that misses its target (null: the KPI's event did not
    happen, e.g. no lock-up jerk without slip; a miss only for relock)."""
    out = []
    for limit in LIMITS:
        for case, kpis in results:
            if not _applies(limit, case):
                continue
            value = kpis.get(limit.kpi)
            bound = bound_for(limit, case)
            if limit.missed(value, bound):
                out.append((limit, case, value))
    return out


#: the KPIs the benchmark reports, in its table's order
KPIS = ("shunt_pct", "hump_pct", "overshoot_pct", "overshoot_qs_pct", "residual_shuffle_pct",
        "relock_s", "slip_energy_j", "lockup_jerk_m_s3")


def run_matrix(selected: Sequence[RobustCase], calibration_json: str = "",
               cluster: ClusterSpec | None = None, results: str | Path | None = None,
               progress: Callable[[int, int], None] | None = None
               ) -> list[tuple[RobustCase, dict[str, Any]]]:
    """Every case's KPIs (on Dask: ``cluster``, default a local cluster), in order."""
    out = run_cases([c.case(calibration_json) for c in selected], cluster=cluster,
                    results=results, progress=progress)
    return list(zip(selected, out, strict=True))


def worst(results: Sequence[tuple[RobustCase, dict[str, Any]]]
          ) -> dict[str, tuple[RobustCase, float | None]]:
    """The worst case per KPI (a null relock is the worst relock)."""
    out: dict[str, tuple[RobustCase, float | None]] = {}
    for kpi in KPIS:
        def key(item: tuple[RobustCase, dict[str, Any]], kpi: str = kpi) -> float:
            value = item[1].get(kpi)
            if value is None:
                return float("inf") if kpi == "relock_s" else float("-inf")
            return float(value)
        case, kpis = max(results, key=key)
        out[kpi] = (case, kpis.get(kpi))
    return out


def summary(results: Sequence[tuple[RobustCase, dict[str, Any]]],
            calibration: str | None = None, ecu_params: Sequence[str] = ()) -> dict[str, Any]:
    """JSON-ready: the matrix version, every case's KPIs, the worst per KPI (with the
    command that replays it, ``calibration`` and ``ecu_params`` as the benchmark ran), the
    misses."""
    return {
        "matrix_version": MATRIX_VERSION,
        "cases": [{"case": c.label, "scenario": c.scenario, "gear": c.gear,
                   "perturbation": c.perturbation,
                   **{k: kpis.get(k) for k in KPIS}} for c, kpis in results],
        "worst": {k: {"case": c.label, "value": v,
                      "replay": replay_command(c, calibration, ecu_params)}
                  for k, (c, v) in worst(results).items()},
        "misses": [{"kpi": lim.kpi, "limit": lim.nominal if lim.nominal is not None and
                    c.perturbation == "nominal" else lim.worst, "what": lim.why,
                    "case": c.label, "value": v} for lim, c, v in violations(results)],
    }
