"""The first peak of a tip-out that no clamp strategy beats with a given actuator: an oracle.

A tip-out is isolated only while the clutch slips, and it slips only while its capacity is
below the torque it would carry. The engine torque falls at |dT/dt| (S3: 80 N m in 0.1 s); a
first-order actuator of lag tau lowers the capacity C at most at C/tau (asked for 0). Once
|dT/dt| > C/tau >= T/tau the capacity cannot keep below the falling torque, the clutch locks,
and the rest of the fall reaches the wheels as through a rigid clutch: with tau = 0.1 s that is
any torque below 80 N m, i.e. all of S3's fall.

The oracle measures that floor on the plant itself. It knows the plant exactly and acts with
no delay: before the event it holds the clamp at the engine torque's static capacity plus
:data:`MARGIN` (less than any real controller can hold: it cannot know the torque better);
from the instant the pedal moves it asks for 0 whenever the clamp is above the engine torque's
capacity (the actuator's fastest fall) and for that capacity otherwise (time-optimal for a
first-order actuator). Its first peak is the floor the ECU's is measured against; what the ECU
loses beyond it is the controller's (detection, margin, delay), the rest the actuator's.

The blind oracle is the same but for the clamp before the event: the one an ECU must hold that
does not know the friction yet, enough to keep a clutch :data:`WEAKEST` of the calibrated
friction locked on the engine torque. Behind a 50 ms actuator that costs it nothing; behind a
0.1 s one it starts the race further above the falling torque.

The sampled oracle is the oracle held to causality, as any ECU of this rig is: it starts the
release at the first task period whose inputs show the moved pedal (:func:`sampled_detect_s`:
the period's sampling and the case's input delay; no debounce, no estimate). It still knows
the plant and the friction exactly. What it leaves, first peak and hump, no ECU sampling at
that period behind that actuator is known to beat: the benchmark's bound for a tip-out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hil.analysis.kpi import compute_kpis
from hil.params import build_calibration, parse_params
from hil.studies.robust import SCENARIOS, RobustCase
from plant.params import default_params
from plant.quasi_static import RIGID_ACCEL
from plant.runner import PlantRunner
from plant.scenario import load_scenario

__all__ = ["MARGIN", "TIP_OUT_SCENARIOS", "WEAKEST", "OracleResult", "bound_rows", "ecu_handicaps",
           "oracle_tip_out", "sampled_detect_s", "slow_tip_outs"]

#: the oracle's clamp above the engine torque's static capacity before the event: 2 %, the
#: least that keeps a steady clutch locked through the plant's own torque ripple
MARGIN = 0.02
#: the weakest clutch the idle clamp must keep locked, as a share of the calibrated friction:
#: the matrix's mu-15 % (nothing tells an ECU the friction before the clutch slips)
WEAKEST = 0.85
#: the matrix's tip-out scenarios (the falling torque the actuator has to outrun)
TIP_OUT_SCENARIOS = ("S3",)


@dataclass(frozen=True)
class OracleResult:
    case: str
    shunt_pct: float  # the oracle's first peak, % of the step
    hump_pct: float  # its hump (hil.analysis.kpi): what the first peak leaves past 0.5 s
    locked_s: float | None  # how long after the pedal moved the clutch stayed locked (None:
    # it never slipped)


def oracle_tip_out(case: RobustCase, blind: bool = False, detect_s: float = 0.0,
                   idle_factor: float | None = None) -> OracleResult:
    """The oracle's run of ``case`` (a tip-out) on the Python plant, 1 ms at a time.
    ``blind``: before the event it holds the clamp an ECU that does not know the friction
    must hold, :data:`WEAKEST` below the calibrated one's capacity, instead of
    :data:`MARGIN` above the true one's; ``idle_factor``: that clamp as a multiple of the
    engine torque's capacity instead. ``detect_s``: it starts the release that long after
    the pedal moves (an ECU's detection; bench/bench_release_race.py)."""
    scen_over, model_over, _ = parse_params(case.params())
    model_over.pop("input_delay_s", None)  # the oracle has no delay: that is the point
    scenario = load_scenario(SCENARIOS[case.scenario][0]).with_overrides(**scen_over)
    runner = PlantRunner(scenario, compiled=False, **model_over)
    p = runner.params
    full_n = p.clamp_force_max_n
    clamp_per_nm = 1.0 / (p.mu_stick * runner.model.mu_scale * p.clutch_radius_m)
    release_per_nm = clamp_per_nm * (1.0 + MARGIN)
    if idle_factor is not None:
        idle_per_nm = clamp_per_nm * idle_factor
    elif blind:
        idle_per_nm = 1.0 / (p.mu_stick * WEAKEST * p.clutch_radius_m)
    else:
        idle_per_nm = release_per_nm
    event_k = int(round((scenario.event_s + detect_s) / runner.model.step_s))
    while not runner.done:
        released = runner.k >= event_k
        target_n = min(full_n, abs(runner.engine_torque_nm) * (
            release_per_nm if released else idle_per_nm))
        falling = released and runner.state.clamp_force_n > target_n
        runner.advance(0.0 if falling else target_n, 1)
    series = runner.arrays()
    t, slip = series["t_s"], series["slip_rad_s"]
    kpis = compute_kpis(t, series["accel_m_s2"], scenario.event_s, slip_rad_s=slip,
                        clutch_loss_w=series["clutch_loss_w"], locked=slip == 0.0,
                        accel_rigid_m_s2=series[RIGID_ACCEL])
    after = t >= scenario.event_s
    slipping = np.flatnonzero(after & (slip != 0.0))
    locked_s = float(t[slipping[0]] - scenario.event_s) if slipping.size else None
    return OracleResult(case.label, float(kpis["shunt_pct"]), float(kpis["hump_pct"]), locked_s)


def sampled_detect_s(case: RobustCase, task_period_s: float) -> float:
    """How long after the pedal moves a task of period ``task_period_s`` can first act on it
    in ``case`` (s): the first period (from the run's start) whose inputs, read the case's
    input delay late, show the moved pedal; its command acts from that plant step on. The
    in-process loop's timing (:mod:`hil.rig.mil`), independent of any controller."""
    scen_over, model_over, _ = parse_params(case.params())
    scenario = load_scenario(SCENARIOS[case.scenario][0]).with_overrides(**scen_over)
    step_s = default_params().step_s
    every = int(round(task_period_s / step_s))
    event_k = int(round(scenario.event_s / step_s))
    delay_k = int(round(float(model_over.get("input_delay_s", 0.0)) / step_s))
    tick_k = ((event_k + delay_k) // every + 1) * every  # its inputs: step tick - delay > event
    return (tick_k - event_k) * step_s


def slow_tip_outs(selected: Sequence[RobustCase], min_tau_s: float = 0.05
                  ) -> list[RobustCase]:
    """The tip-out cases of ``selected`` whose actuator lag is at least ``min_tau_s``."""
    out = []
    for case in selected:
        _, model, _ = parse_params(case.params())
        if case.scenario in TIP_OUT_SCENARIOS and model.get("actuator_tau_s", 0.0) >= min_tau_s:
            out.append(case)
    return out


def ecu_handicaps(case: RobustCase, calibration: Any) -> tuple[float, float]:
    """What ``calibration``'s ECU starts a tip-out with in ``case`` (its in-process run, the
    case's input delay included): how long after the pedal moved it first reports TIP_OUT
    (s), and its clamp at the pedal over the capacity the engine torque needs at the true
    friction (its idle clamp's factor)."""
    from ecu.modes import TIP_OUT
    from hil.params import scenario_with
    from hil.rig.mil import run

    scen, model, _ = parse_params(case.params())
    scenario = scenario_with(SCENARIOS[case.scenario][0], scen)
    trace = run(scenario, calibration, **model)
    t = np.asarray(trace["t_s"])
    seen = np.flatnonzero(np.asarray(trace["ecu_mode"]) == TIP_OUT)
    detect = float(t[seen[0]] - scenario.event_s) if seen.size else float("inf")
    p = default_params()
    per_nm = 1.0 / (p.mu_stick * model.get("mu_scale", 1.0) * p.clutch_radius_m)
    k = int(np.searchsorted(t, scenario.event_s))
    factor = float(trace["clamp_force_n"][k] / (abs(trace["engine_torque_nm"][k]) * per_nm))
    return detect, factor


def bound_rows(selected: Sequence[RobustCase], shipped: dict[str, dict[str, Any]],
               calibration: Any = None) -> list[dict[str, Any]]:
    """Per slow-actuator tip-out: the shipped calibration's first peak, the oracle's, the
    blind oracle's (the idle clamp of an ECU that does not know the friction), the sampled
    oracle's first peak and hump (at ``calibration``'s task period, the default one's
    without it) and, with ``calibration``, the oracle's given that ECU's handicaps
    (:func:`ecu_handicaps`: it starts when the ECU detected the tip-out, from the ECU's idle
    clamp)."""
    period_s = (calibration or build_calibration({})).task_period_us * 1e-6
    rows = []
    for case in slow_tip_outs(selected):
        oracle = oracle_tip_out(case)
        sampled = oracle_tip_out(case, detect_s=sampled_detect_s(case, period_s))
        row = {"case": case.label, "shipped_shunt_pct": shipped[case.label]["shunt_pct"],
               "shipped_hump_pct": shipped[case.label]["hump_pct"],
               "oracle_shunt_pct": oracle.shunt_pct, "oracle_locked_s": oracle.locked_s,
               "blind_oracle_shunt_pct": oracle_tip_out(case, blind=True).shunt_pct,
               "sampled_oracle_shunt_pct": sampled.shunt_pct,
               "sampled_oracle_hump_pct": sampled.hump_pct}
        if calibration is not None:
            detect, factor = ecu_handicaps(case, calibration)
            row.update(detect_s=detect, idle_factor=factor,
                       handicapped_oracle_shunt_pct=oracle_tip_out(
                           case, detect_s=detect, idle_factor=factor).shunt_pct)
        rows.append(row)
    return rows
