"""A tip-in's shunt, hump and relock with everything an ECU lacks: a closing oracle.

The hump floor (:mod:`hil.studies.hump_floor`) takes the slip the ECU left as given. This
asks what a controller that knows the plant exactly, and acts with no delay, can trade
between the three tip-in targets when it picks the slip itself. Its clutch torque follows one
family of strategies, the ECU's own shape made ideal:

* before the event, a clamp :data:`MARGIN` above the engine torque's static capacity;
* from the instant the pedal moves, the clutch drops to ``drop`` x the torque it carried (the
  ECU's ``ff_start``) and rises at ``rise_nm_s`` until it reaches the torque the locked
  clutch would carry (Te - If n a/rw, a the car's acceleration: the slip then holds);
* ``hold_s`` after the pedal moved, the excess ``excess_nm`` = E above that torque ramps in
  over ``excess_in_s`` and stays until the clutch locks: the slip closes at E/If, a constant
  rate (the planned closing's shape, :func:`ecu.controller.closing_plan`);
* once locked, a clamp :data:`LOCKED_MARGIN` above the engine torque's capacity.

The clamp force for a torque uses the plant's own friction (Stribeck while slipping) and the
command inverts the plant's first-order actuator exactly (rate- and range-limited as the
plant's is). A faster rise leaves less slip and so less momentum to spend; a larger excess
relocks sooner and humps more; an excess in the first-peak window counts as first peak. The
grid's best point is the best of this family, not a proven floor: an ECU that beats it beats
the family. No point meeting all three targets says they conflict for this family (as the
hump floor says for S2 in 1st gear). A rise that overtakes the torque the still locked clutch
carries keeps it locked through the event (no slip: the open-loop shunt).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from hil.analysis.kpi import compute_kpis
from hil.params import parse_params
from hil.studies.robust import SCENARIOS, RobustCase
from plant.physics import stribeck_mu
from plant.quasi_static import RIGID_ACCEL
from plant.runner import PlantRunner
from plant.scenario import load_scenario

__all__ = ["LOCKED_MARGIN", "MARGIN", "OraclePoint", "Strategy", "best_point", "oracle_tip_in",
           "sweep"]

#: the clamp above the engine torque's static capacity before the event: the release oracle's
#: 2 %, the least that keeps a steady clutch locked through the plant's own torque ripple
MARGIN = 0.02
#: the clamp above the engine torque's capacity once relocked: 30 %, ample for the lock-up's
#: own transient (the carried torque swings about 10 % after S1's lock-up)
LOCKED_MARGIN = 0.30
#: a slip counts as established (and its return to 0 as the relock) above this, rad/s: the
#: first milliseconds' slip of the drop is no closing
_SLIPPING_RAD_S = 2.0


@dataclass(frozen=True)
class Strategy:
    """One member of the family (see the module's docstring)."""

    drop: float  # of the carried torque, at the pedal
    rise_nm_s: float
    excess_nm: float
    hold_s: float  # after the pedal, before the excess ramps in
    excess_in_s: float


@dataclass(frozen=True)
class OraclePoint:
    strategy: Strategy
    shunt_pct: float
    hump_pct: float
    relock_s: float | None
    slip_energy_j: float

    def meets(self, shunt_max_pct: float, hump_max_pct: float, relock_max_s: float) -> bool:
        return (self.shunt_pct <= shunt_max_pct and self.hump_pct <= hump_max_pct
                and self.relock_s is not None and 0.1 < self.relock_s <= relock_max_s)


def oracle_tip_in(case: RobustCase, strategy: Strategy) -> OraclePoint:
    """The oracle's run of ``case`` (a tip-in) on the Python plant, 1 ms at a time."""
    scen_over, model_over, _ = parse_params(case.params())
    model_over.pop("input_delay_s", None)  # no delay: that is the point
    scenario = load_scenario(SCENARIOS[case.scenario][0]).with_overrides(**scen_over)
    runner = PlantRunner(scenario, compiled=False, **model_over)
    p, model = runner.params, runner.model
    mu_scale, radius, full = model.mu_scale, p.clutch_radius_m, p.clamp_force_max_n
    tau_s = float(model_over.get("actuator_tau_s", p.actuator_tau_s))
    invert = 1.0 / (1.0 - math.exp(-model.step_s / tau_s)) if tau_s > 0.0 else 1.0
    event_k = int(round(scenario.event_s / model.step_s))
    carried_nm, v_before = abs(runner.engine_torque_nm), runner.state.v_m_s
    slipped = relocked = False
    while not runner.done:
        st, te = runner.state, runner.engine_torque_nm
        accel = (st.v_m_s - v_before) / model.step_s
        v_before = st.v_m_s
        slip = abs(st.omega_e_rad_s - model.ratio * st.omega_t_rad_s)
        slipped = slipped or slip > _SLIPPING_RAD_S
        relocked = relocked or (slipped and st.locked)
        if runner.k < event_k:
            carried_nm = abs(te)
            force = carried_nm * (1.0 + MARGIN) / (p.mu_stick * mu_scale * radius)
        elif relocked:
            force = abs(te) * (1.0 + LOCKED_MARGIN) / (p.mu_stick * mu_scale * radius)
        else:
            closing = te - p.flywheel_inertia_kg_m2 * model.ratio * accel / p.wheel_radius_m
            force = _force_n(strategy, (runner.k - event_k) * model.step_s, carried_nm,
                             closing, slip, st.locked, p, mu_scale)
        command = st.clamp_force_n + (min(force, full) - st.clamp_force_n) * invert
        runner.advance(min(full, max(0.0, command)), 1)
    s = runner.arrays()
    kpis = compute_kpis(s["t_s"], s["accel_m_s2"], scenario.event_s, slip_rad_s=s["slip_rad_s"],
                        clutch_loss_w=s["clutch_loss_w"], locked=s["slip_rad_s"] == 0.0,
                        accel_rigid_m_s2=s[RIGID_ACCEL])
    return OraclePoint(strategy, float(kpis["shunt_pct"]),
                       float(kpis["hump_pct"]), kpis["relock_s"],
                       float(kpis["slip_energy_j"] or 0.0))


def _force_n(s: Strategy, after_s: float, carried_nm: float, locked_nm: float, slip: float,
             locked: bool, p: Any, mu_scale: float) -> float:
    """The clamp force (N) for the strategy's torque ``after_s`` after the pedal moved."""
    ramp = s.drop * carried_nm + s.rise_nm_s * after_s
    share = 1.0 if s.excess_in_s <= 0.0 else (after_s - s.hold_s) / s.excess_in_s
    target = min(ramp, locked_nm + s.excess_nm * min(1.0, max(0.0, share)))
    mu = p.mu_stick * mu_scale if locked else stribeck_mu(slip, p, mu_scale)
    return max(0.0, target) / (mu * p.clutch_radius_m)


def sweep(case: RobustCase, strategies: Iterable[Strategy]) -> list[OraclePoint]:
    """The oracle on every strategy of the grid."""
    return [oracle_tip_in(case, s) for s in strategies]


def best_point(points: Sequence[OraclePoint], shunt_max_pct: float, hump_max_pct: float,
               relock_max_s: float) -> dict[str, Any]:
    """The grid's least hump among the points that meet the shunt and relock targets (None:
    no such point), and whether a point meets all three."""
    in_time = [q for q in points if q.meets(shunt_max_pct, math.inf, relock_max_s)]
    return {"least_hump": min(in_time, key=lambda q: q.hump_pct, default=None),
            "all_targets": any(q.meets(shunt_max_pct, hump_max_pct, relock_max_s)
                               for q in points)}
