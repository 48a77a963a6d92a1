"""Each benchmark miss against the bound the benchmark computes for it: out of reach, or the
controller's.

Two bounds, each from its own module, each with what it assumes:

* a tip-in's hump against the floor of its slip by its own relock
  (:mod:`hil.studies.hump_floor`, ``floor_at_relock_pct``): the least constant excess that
  spends the slip's momentum between its peak and when the ECU relocked. Above the target,
  no closing of that slip relocking then meets it: only a smaller slip (a larger first peak)
  or a later relock could. It takes the ECU's slip and relock as given;
* a slow-actuator tip-out's first peak (and its overshoot, the same peak) against the
  release oracle (:mod:`hil.studies.release_bound`, ``oracle_shunt_pct``): it knows the
  plant, holds the clamp 2 % above the engine torque's capacity and drives the actuator at
  its fastest from the instant the pedal moves. Above the target, no release with that
  actuator meets it from a clamp that keeps the clutch locked before the event (2 %: the
  plant's own torque ripple), whatever it knows. (The oracle given the ECU's own detection and idle
  clamp is no bound: the ECU holds less than a blind clamp, and beats it in places.)

A miss with neither bound, or whose bound meets the target, is the controller's.
"""

from __future__ import annotations

from typing import Any

__all__ = ["TIP_OUT_BOUNDS", "classify", "counts"]

#: the KPIs a tip-out's first peak sets (its overshoot is that peak, its hump what it
#: leaves past 0.5 s), each with the sampled oracle's reading that bounds it
TIP_OUT_BOUNDS = {"shunt_pct": "sampled_oracle_shunt_pct",
                  "overshoot_pct": "sampled_oracle_shunt_pct",
                  "hump_pct": "sampled_oracle_hump_pct"}


def _bound(miss: dict[str, Any], floors: dict[str, dict[str, Any]],
           releases: dict[str, dict[str, Any]]) -> tuple[float | None, str]:
    """The miss's bound (same unit as its value; None: none) and where it comes from."""
    if miss["kpi"] == "hump_pct" and miss["case"] in floors:
        return floors[miss["case"]].get("floor_at_relock_pct"), "hump floor by its relock"
    release = releases.get(miss["case"], {})
    key = TIP_OUT_BOUNDS.get(miss["kpi"], "")
    if key in release:
        return release[key], "sampled release oracle"
    return None, "-"


def classify(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """Every miss of ``summary`` (:func:`hil.studies.robust.summary` with the report's
    ``hump_floor`` and ``release_oracle`` rows) with its bound, the bound's source and
    whether the bound itself misses the target (``out_of_reach``)."""
    floors = {r["case"]: r for r in summary.get("hump_floor", [])}
    releases = {r["case"]: r for r in summary.get("release_oracle", [])}
    out = []
    for miss in summary["misses"]:
        bound, source = _bound(miss, floors, releases)
        out.append({**miss, "bound": bound, "bound_from": source,
                    "out_of_reach": bound is not None and bound > miss["limit"]})
    return out


def counts(classified: list[dict[str, Any]]) -> dict[str, int]:
    """How many misses are out of reach of their bound, and how many are the controller's."""
    reach = sum(1 for m in classified if m["out_of_reach"])
    return {"misses": len(classified), "out_of_reach": reach,
            "controller": len(classified) - reach}
