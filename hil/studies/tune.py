"""Calibration by optimisation (``hil tune``): scipy's differential evolution over the
feed-forward law's calibration values, then a compass search from its best
(:mod:`hil.studies.compass`: one value at a time, as they were once swept by hand), each
candidate scored on the robustness benchmark's training cases, evaluated on Dask.

The score is the sum over the training cases of every benchmark limit's squared excess
(value / limit - 1, 0 when met; a never-relocking case counts 4), plus a small pull towards
less clutch wear (mean slip energy over 1410 J, the paper's S1) and smaller lock-up jerk, so
among calibrations that meet the limits the one that wears the clutch least wins. The
held-out cases (:data:`HELD_OUT`) are never scored during the search and are reported
separately: a calibration that only fits its training cases shows there.

The search scores the calibration as it ships: with the base calibration's clamp-force servo
(its gate shuts it for a fast actuator, so the nominal cases score the law alone), and it
starts from the base calibration's own values (``x0``: the first member of the population),
so it never ends worse on the training cases than the calibration it starts from. (Searching
with the servo off, as before, missed that the servo makes a faster tip-out ramp pay: 0.15 s
instead of 0.52 s took the matrix from 164 to 131 misses with no case worse.)
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ecu.calibration import Calibration
from ecu.units import GAIN_LSB, SLIP_LSB_RAD_S, UNM
from hil.studies import robust
from hil.studies.compass import compass_search, revert_unneeded
from hil.studies.engine import ClusterSpec, dask_client
from hil.studies.sweep import run_case
from hil.studies.tune_fleet import (
    HELD_OUT_FLEET,
    TRAINING_FLEET,
    fleet_cases,
    fleet_score,
    run_with_cars,
)

__all__ = ["HELD_OUT", "PARAMETERS", "TRAINING", "Knob", "apply", "held_out_score", "knobs_of",
           "score", "ships", "tune", "winner"]


@dataclass(frozen=True)
class Knob:
    """One tuned value: its range in physical units and where it goes in the calibration."""

    name: str
    low: float
    high: float
    unit: str
    why: str


#: what the optimiser may change, with the range it searches
PARAMETERS: tuple[Knob, ...] = (
    Knob("ff_start", 0.3, 1.0, "", "fraction of the carried torque the clutch drops to"),
    Knob("ff_ramp_s", 0.02, 0.4, "s", "the feed-forward's ramp to the desired torque"),
    Knob("ff_start_tip_out", 0.0, 1.0, "", "... at a tip-out"),
    Knob("ff_ramp_tip_out_s", 0.02, 0.6, "s", "... at a tip-out"),
    Knob("gain", 10.0, 150.0, "N m s/rad", "the I-correction's gain (1st gear)"),
    Knob("idle_margin", 1.05, 2.0, "", "idle clamp over the carried torque"),
    Knob("idle_offset_nm", 2.0, 40.0, "N m", "idle clamp above that"),
    Knob("du_max", 0.05, 1.5, "rad/s^2", "re-engagement's extra acceleration, large slip"),
    Knob("du_min", 0.02, 0.8, "rad/s^2", "... on the final approach"),
    Knob("control_s", 0.15, 0.8, "s", "I-control before re-engagement"),
    Knob("slip_target", 1.0, 10.0, "rad/s", "the micro-slip held through the event"),
    Knob("slip_kp", 0.0, 2.0, "N m s/rad", "clutch torque per rad/s of slip above it"),
    Knob("slip_release_s", 0.05, 1.0, "s", "the micro-slip target's fall to 0 when closing"),
    # the closing rate sets the hump: the clutch torque above the locked one is If x rate
    Knob("close_rate", 5.0, 50.0, "rad/s^2", "the slip's fastest fall the I-law follows, closing"),
    Knob("close_rate_rise", 0.0, 80.0, "rad/s^3", "... rising so a slip still closes in time"),
    # a tip-in's planned closing (controller.closing_plan): when the slip reaches 0, and the
    # torque per rad/s the slip lags the plan
    Knob("close_plan_s", 1.2, 1.5, "s", "a tip-in's slip planned to 0 this long after it"),
    Knob("close_kp", 0.2, 2.0, "N m s/rad", "clutch torque per rad/s behind the plan"),
    # ... and its shape (controller.closing_plan): when it starts, and its rate's rise and
    # fall (hand-swept at matrix v3; at v4 one-at-a-time moves traded humps for nominal misses)
    Knob("close_start_s", 0.1, 0.35, "s", "a tip-in's planned closing starts this long after it"),
    Knob("close_up_s", 0.05, 0.5, "s", "the planned rate's rise to its constant value"),
    Knob("close_land_s", 0.03, 0.3, "s", "... and its fall to 0 at the plan's end"),
    Knob("close_up_g1", 0.0, 1.0, "", "1st gear's share of that rise (GearCal.close_up_q8)"),
    # a clutch stronger than calibrated first-peaks until it slips (ecu.friction.hedged)
    Knob("friction_hedge", 0.7, 1.0, "", "of the learnt friction assumed until a slip"),
    # ... and until the learner has it (ecu.friction.friction_scale)
    Knob("friction_rate", 0.1, 1.0, "", "of the way to each period's friction estimate"),
)

#: the scenarios and perturbations the search scores (all gears); the rest is held out. Both
#: sides of the friction's tolerance: a weak clutch sets the humps and relock, a strong one
#: the first peak (with the weak one alone the search cut the micro-slip target to 5.8 rad/s,
#: and the strong clutch's first peak in 1st gear went 6.6-7.7 -> 9.2-9.4 %: only the
#: held-out cases saw it)
TRAINING = (("S1", "S2", "S3", "T50"),
            ("nominal", "lag-100ms", "delay-10ms", "mu-15%", "mu+15%", "gross", "tyre+20%"))


def training_cases() -> list[robust.RobustCase]:
    return robust.cases(TRAINING[0], None, TRAINING[1])


def held_out_cases() -> list[robust.RobustCase]:
    train = {c.label for c in training_cases()}
    return [c for c in robust.cases() if c.label not in train]


HELD_OUT = "every benchmark case not in TRAINING (T130, and the other perturbations)"


def apply(base: Calibration, x: Sequence[float]) -> Calibration:
    """``base`` (a feed-forward law calibration) with the knobs' values ``x`` (physical)."""
    v = dict(zip((k.name for k in PARAMETERS), x, strict=True))
    steps = 1.0 / (base.task_period_us * 1e-6)
    k = int(round(v["gain"] / GAIN_LSB))
    return replace(
        base, ff_start_q8=int(round(v["ff_start"] * 256)),
        ff_ramp_q16=max(1, int(round(65536 / max(1.0, v["ff_ramp_s"] * steps)))),
        ff_start_tip_out_q8=int(round(v["ff_start_tip_out"] * 256)),
        ff_ramp_tip_out_q16=max(1, int(round(65536 / max(1.0, v["ff_ramp_tip_out_s"] * steps)))),
        gain_tip_in=k, gain_backlash=k, gain_tip_out=k,
        idle_margin_q8=int(round(v["idle_margin"] * 256)),
        idle_offset_unm=int(round(v["idle_offset_nm"] / UNM)),
        reengage_du_max=int(round(v["du_max"] * 1000)),
        reengage_du_min=int(round(min(v["du_min"], v["du_max"]) * 1000)),
        control_steps=max(1, int(round(v["control_s"] * steps))),
        slip_target_raw=int(round(v["slip_target"] / SLIP_LSB_RAD_S)),
        slip_kp_unm=int(round(v["slip_kp"] * SLIP_LSB_RAD_S / UNM)),
        slip_release_q16=max(1, int(round(65536 / max(1.0, v["slip_release_s"] * steps)))),
        close_rate_reengage_raw=max(1, int(round(v["close_rate"] / (SLIP_LSB_RAD_S * steps)))),
        close_rate_rise_q8=int(round(v["close_rate_rise"] * 256 / (SLIP_LSB_RAD_S * steps**2))),
        close_plan_steps=max(1, int(round(v["close_plan_s"] * steps))),
        close_kp_unm=int(round(v["close_kp"] * SLIP_LSB_RAD_S / UNM)),
        close_start_steps=max(1, int(round(v["close_start_s"] * steps))),
        close_up_steps=int(round(v["close_up_s"] * steps)),
        close_land_steps=max(1, int(round(v["close_land_s"] * steps))),
        friction_hedge_q12=int(round(v["friction_hedge"] * 4096)),
        friction_rate_q8=int(round(v["friction_rate"] * 256)),
        gears=tuple(replace(g, close_up_q8=int(round(v["close_up_g1"] * 256)))
                    if g.gear == 1 else g for g in base.gears))


#: a missed target of the nominal car counts this many corner-case misses: the nominal car is
#: the one driven every day and its targets are the issue's first (shunt 3 %, relock 1.5 s);
#: with equal weights the search traded 6 more nominal misses for 10 fewer corner ones
NOMINAL_WEIGHT = 10.0


def score(results: Sequence[tuple[robust.RobustCase, dict[str, Any]]]) -> float:
    """Lower is better: one per missed target (:data:`NOMINAL_WEIGHT` on the nominal car)
    plus its squared excess, at most 1 (so a miss the physics forces, a slow actuator's
    tip-out 3-4x over its limit, cannot outweigh several nominal misses a calibration can
    avoid: with the excess alone the search traded nine nominal misses for a smaller tip-out
    excess), then clutch wear and lock-up jerk."""
    total = 0.0
    for lim, case, value in robust.violations(results):
        total += (robust.miss_cost(value, robust.bound_for(lim, case))
                  * (NOMINAL_WEIGHT if case.perturbation == "nominal" else 1.0))
    wear = float(np.mean([k.get("slip_energy_j") or 0.0 for _, k in results]))
    jerk = float(np.mean([k.get("lockup_jerk_m_s3") or 0.0 for _, k in results]))
    return total + 0.05 * wear / 1410.0 + 0.02 * jerk


def evaluate(base_json: str, cases: Sequence[robust.RobustCase], fleet: tuple[int, int],
             x: Sequence[float]) -> dict[str, Any]:
    """One candidate, on one worker: its score (the matrix's cases', plus the fleet's
    (:mod:`hil.studies.tune_fleet`) over ``fleet``'s cars, (seed, count)) and the figures
    the trade-off plot needs."""
    cal = apply(Calibration.from_json(base_json), x)
    cal_json = cal.to_json()
    results = [(c, run_case(c.case(cal_json))) for c in cases]
    cars = fleet_score([run_case(c) for c in fleet_cases(fleet, cal_json)])
    worst = robust.worst(results)
    return {"x": list(x), "score": score(results) + cars, "fleet_score": cars,
            "worst_shunt_pct": worst["shunt_pct"][1],
            "mean_slip_energy_j": float(np.mean([k.get("slip_energy_j") or 0.0
                                                 for _, k in results])),
            "misses": len(robust.violations(results))}


def knobs_of(cal: Calibration) -> list[float]:
    """The knobs' physical values in ``cal`` (the inverse of :func:`apply`), each inside its
    search range."""
    steps = 1.0 / (cal.task_period_us * 1e-6)
    first = cal.gear(1)
    v = {"ff_start": cal.ff_start_q8 / 256, "ff_ramp_s": 65536 / cal.ff_ramp_q16 / steps,
         "ff_start_tip_out": cal.ff_start_tip_out_q8 / 256,
         "ff_ramp_tip_out_s": 65536 / cal.ff_ramp_tip_out_q16 / steps,
         "gain": cal.gain_tip_in * GAIN_LSB, "idle_margin": cal.idle_margin_q8 / 256,
         "idle_offset_nm": cal.idle_offset_unm * UNM,
         "du_max": cal.reengage_du_max / 1000, "du_min": cal.reengage_du_min / 1000,
         "control_s": cal.control_steps / steps,
         "slip_target": cal.slip_target_raw * SLIP_LSB_RAD_S,
         "slip_kp": cal.slip_kp_unm * UNM / SLIP_LSB_RAD_S,
         "slip_release_s": 65536 / cal.slip_release_q16 / steps,
         "close_rate": cal.close_rate_reengage_raw * SLIP_LSB_RAD_S * steps,
         "close_rate_rise": cal.close_rate_rise_q8 / 256 * SLIP_LSB_RAD_S * steps**2,
         "close_plan_s": cal.close_plan_steps / steps,
         "close_kp": cal.close_kp_unm * UNM / SLIP_LSB_RAD_S,
         "close_start_s": cal.close_start_steps / steps,
         "close_up_s": cal.close_up_steps / steps, "close_land_s": cal.close_land_steps / steps,
         "friction_hedge": cal.friction_hedge_q12 / 4096,
         "friction_rate": cal.friction_rate_q8 / 256,
         "close_up_g1": first.close_up_q8 / 256 if first is not None else 1.0}
    return [min(max(v[k.name], k.low), k.high) for k in PARAMETERS]


def tune(base: Calibration, seed: int = 1, budget: int = 400,
         cluster: ClusterSpec | None = None,
         progress: Callable[[int, int, float], None] | None = None,
         cases: Sequence[robust.RobustCase] | None = None,
         fleet: tuple[int, int] = TRAINING_FLEET) -> tuple[Calibration, list[dict[str, Any]]]:
    """The best calibration found within ``budget`` candidate evaluations (scored on
    ``cases``, default :func:`training_cases`, and ``fleet``'s cars: (seed, count), count 0
    for none), and every candidate's figures (for the trade-off plot). Differential
    evolution spends about half the budget (whole generations), then a compass search
    (:mod:`hil.studies.compass`) from its best the rest, and a few rounds more put back the
    base's values the best does not need. Deterministic for a seed and budget."""
    from scipy.optimize import differential_evolution

    bounds = [(k.low, k.high) for k in PARAMETERS]
    popsize = 4  # x 23 knobs = 92 candidates per generation
    per_generation = popsize * len(PARAMETERS)
    maxiter = max(1, budget // 2 // per_generation - 1)
    evaluated: list[dict[str, Any]] = []
    fn = functools.partial(evaluate, base.to_json(), list(cases or training_cases()), fleet)
    total = max(budget, per_generation * (maxiter + 1))
    with dask_client(cluster or ClusterSpec()) as client:
        def parallel_map(func: Callable[[Any], float], xs: Any) -> list[float]:
            rows = client.gather(client.map(fn, [list(map(float, x)) for x in xs],
                                            pure=False))
            evaluated.extend(rows)
            if progress is not None:
                progress(len(evaluated), total, min(r["score"] for r in evaluated))
            return [r["score"] for r in rows]

        result = differential_evolution(
            _unused, bounds, seed=seed, popsize=popsize, maxiter=maxiter, tol=0.0,
            polish=False, updating="deferred", workers=parallel_map, x0=knobs_of(base))
        batch = functools.partial(parallel_map, _unused)
        key = functools.partial(_calibration_key, base)
        x, fx = compass_search(batch, list(result.x), float(result.fun), bounds,
                               total - len(evaluated), key=key)
        x, _, _ = revert_unneeded(batch, x, fx, knobs_of(base), key=key)
    return apply(base, x), evaluated


def _calibration_key(base: Calibration, x: list[float]) -> str:
    """What a candidate's score depends on: its calibration's integers."""
    return apply(base, x).to_json()


def held_out_score(cal: Calibration, cluster: ClusterSpec | None = None,
                   fleet: tuple[int, int] = HELD_OUT_FLEET) -> tuple[float, float]:
    """``cal``'s scores on the held-out cases and on ``fleet``'s cars (neither seen by the
    search), in one Dask study: (matrix, cars)."""
    results, (cars,) = run_with_cars(held_out_cases(), [fleet], cal.to_json(), cluster)
    return score(results), fleet_score(cars)


def ships(mine: tuple[float, float], theirs: tuple[float, float]) -> bool:
    """Whether held-out scores ``mine`` (matrix, cars) beat ``theirs``: lower together and
    no higher on either."""
    return sum(mine) < sum(theirs) and all(m <= t for m, t in zip(mine, theirs, strict=True))


def winner(base: Calibration, best: Calibration, cluster: ClusterSpec | None = None,
           fleet: tuple[int, int] = HELD_OUT_FLEET) -> tuple[Calibration, str]:
    """What to ship, and why: the search's best if it also beats ``base`` on the held-out
    cases and cars (``fleet``) together and is worse on neither, else ``base``. A best that
    only fits its training cases is over-fitted; one that buys cars with the benchmark's
    cases (or the reverse) is a trade of weights, not a better calibration."""
    if best == base:
        return base, "the shipped calibration: the search found nothing better on the " \
                     "training cases"
    mine, theirs = held_out_score(best, cluster, fleet), held_out_score(base, cluster, fleet)
    figures = (f"held-out cases {mine[0]:.4g} against {theirs[0]:.4g}, "
               f"cars {mine[1]:.4g} against {theirs[1]:.4g}")
    if ships(mine, theirs):
        return best, f"the search's best ({figures})"
    return base, ("the shipped calibration: the search's best did not beat it on the "
                  f"held-out cases and cars, or was worse on one ({figures})")


def _unused(x: Any) -> float:  # the map above evaluates; scipy wants a function to hand it
    return math.nan
