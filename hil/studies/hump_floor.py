"""The re-engagement hump's floor: the least hump any closing could give with the slip a
case's controller left, if the clutch must relock by the nominal relock target.

The slip's angular momentum J x w_max (w_max the largest slip after the event) is spent as
clutch torque above the locked torque before the clutch relocks, and the car feels that
torque as the hump. The excess E both slows the engine (E / If) and speeds up the car's side
(E / Jc, the car's inertia through the gear's ratio), so the slip closes at E / J with J =
If Jc / (If + Jc): 16 % below If in 1st gear, 3 % in 3rd. Spent as a constant excess from
the slip's peak to the relock target, the excess is

    floor = J x w_max / (dT x (1.5 - t_max))

of the clutch torque step dT. (With If alone the floor read S1 and S2 in 1st gear 4.47 /
6.89 %, above the 4.25 / 6.57 % the ECU then humped.) A hump target below it cannot be met
together with the relock target by any closing of that slip: only a smaller slip (a larger
first peak) or a later relock can. The first-peak window needs no share of its own: an
excess that rises into the closing is no first peak (past a tip-in's 0.3 s window, matrix
v6: the first-peak shunt reads 0) and the hump target bounds it. (The floor first allowed
only the 3 % first-peak target until 0.5 s and read S2 in 1st gear 7.85 %; the planned
closing, which has no first peak, humped 6.93 %.) An estimate: the torque's share of the
step is taken as the acceleration's. ``ratio`` is the same momentum against what the 5 %
hump allows (above 1: the hump and relock targets do not fit).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from typing import Any

import numpy as np

from hil.analysis.kpi import trace_kpis
from hil.studies import robust

__all__ = ["budget", "car_side_kg_m2", "floor_rows"]

_NOMINAL = {lim.kpi: lim.nominal if lim.nominal is not None else lim.worst
            for lim in robust.LIMITS if not lim.scenarios}  # the targets every tip-in has
HUMP_SHARE = _NOMINAL["hump_pct"] / 100.0
RELOCK_S = _NOMINAL["relock_s"]


def car_side_kg_m2(vehicle: dict[str, Any], gear: int) -> float:
    """The car's inertia as the clutch's driven side sees it in ``gear`` (kg m^2):
    (2 Iw + m rw^2) / n^2, from a calibration's vehicle data."""
    n = float(vehicle["gear_ratios"][str(gear)])
    wheels = 2.0 * vehicle["wheel_inertia_kg_m2"] + vehicle["mass_kg"] * \
        vehicle["wheel_radius_m"] ** 2
    return wheels / (n * n)


def budget(trace: Any, flywheel_kg_m2: float, car_side: float = float("inf"),
           relock_s: float | None = None) -> dict[str, Any]:
    """The momentum to spend (N m s), the budget the targets leave, their ratio and the
    floor (% of the step) for one recorded tip-in (see the module's docstring); ``car_side``
    is Jc in kg m^2 (infinite: the flywheel alone). ``floor_at_relock_pct``: the floor by
    ``relock_s`` (the run's own relock) instead of the target (None without one)."""
    inertia = flywheel_kg_m2 if car_side == float("inf") else \
        flywheel_kg_m2 * car_side / (flywheel_kg_m2 + car_side)
    t = np.asarray(trace["t_s"]) - trace.scenario.event_s
    slip = np.abs(np.asarray(trace["slip_rad_s"]))
    tc = np.asarray(trace["clutch_torque_nm"])
    k = int(np.argmax(np.where(t > 0.0, slip, 0.0)))
    step_nm = float(tc[t > t[-1] - 0.5].mean() - tc[(t > -0.1) & (t <= 0.0)].mean())
    t_max = float(t[k])
    window_s = RELOCK_S - t_max
    allowed = max(0.0, step_nm * HUMP_SHARE * window_s)
    need = inertia * float(slip[k])
    return {"step_nm": step_nm, "slip_max_rad_s": float(slip[k]), "t_max_s": t_max,
            "need_nm_s": need, "budget_nm_s": allowed,
            "floor_pct": _floor_pct(need, step_nm, window_s),
            "floor_at_relock_pct": None if relock_s is None else
            _floor_pct(need, step_nm, relock_s - t_max),
            "ratio": need / allowed if allowed > 0.0 else float("inf")}


def _floor_pct(need_nm_s: float, step_nm: float, window_s: float) -> float:
    """The constant excess that spends ``need_nm_s`` in ``window_s``, % of the step."""
    return (100.0 * need_nm_s / (step_nm * window_s)
            if window_s > 0.0 and step_nm > 0.0 else float("inf"))


def floor_rows(selected: Sequence[robust.RobustCase], calibration: Any,
               missed: Collection[str] = ()) -> list[dict[str, Any]]:
    """Per nominal tip-in among ``selected``, and per tip-in whose label is in ``missed``
    (run in process with ``calibration``): its hump, relock and floors."""
    from hil.params import parse_params, scenario_with
    from hil.rig.mil import run

    flywheel = float(calibration.vehicle["flywheel_inertia_kg_m2"])
    rows = []
    for case in selected:
        if case.scenario == "S3" or (case.perturbation != "nominal"
                                     and case.label not in missed):
            continue
        scen, model, _ = parse_params(case.params())
        trace = run(scenario_with(robust.SCENARIOS[case.scenario][0], scen), calibration,
                    **model)
        kpis = trace_kpis(trace)
        rows.append({"case": case.label, "hump_pct": kpis["hump_pct"],
                     "relock_s": kpis["relock_s"], "nominal": case.perturbation == "nominal",
                     **budget(trace, flywheel, car_side_kg_m2(calibration.vehicle, case.gear),
                              kpis["relock_s"])})
    return rows
