"""The feed-forward law's choices per gear (:class:`ecu.calibration.GearCal`'s Q8 factors),
each measured on the robustness matrix (docs/ecu.md)."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ecu.calibration import GearCal

__all__ = ["feedforward_gears"]


def feedforward_gears(gears: tuple[GearCal, ...]) -> tuple[GearCal, ...]:
    """``gears`` with the feed-forward law's per-gear factors."""
    return tuple(replace(
        g,
        # the micro-slip target's share: the first peak's damper and, falling to 0 as the
        # clutch closes, the hump's source; above 1st gear the first peak has margin and the
        # hump not (T50 5.2 / 7.8 % in 2nd / 3rd with the whole target)
        slip_target_q8={1: 256, 2: 218}.get(g.gear, 230),
        # its fall: 3rd gear slips at its target when control ends (T50 8.3 rad/s), so it
        # closes as the target falls; over 0.67 s, not 0.49 s, T50's hump 7.6 -> 4.3 %
        slip_release_q8=186 if g.gear >= 3 else 256,
        # the control phase's cut for a large tip-in: 1st gear ends control with the most
        # slip (S1 17.2 / 14.7 / 14.7 rad/s in 1st-3rd, S2 29.9 / 19.6 / 16.0, T130 25.1 /
        # 20.9 / 21.1), more with the push's lower share ahead of the target, so its
        # closing takes longest: 1.875x (a period per 3.2 N m, to 0.49 s)
        control_cut_q8=480 if g.gear == 1 else 256,
        # a tip-out in 3rd gear opens the clutch at once (0, not 0.09, of the carried torque) and
        # ramps in 0.10 s, not 0.15 s: its shaft unwinds faster, and the slow ramp let the
        # car decelerate 3.4 % past where it settles (S3: 2.6 %; swept, docs/ecu.md)
        tip_out_start_q8=0 if g.gear >= 3 else 256,
        tip_out_ramp_q8=381 if g.gear >= 3 else 256,
        # a planned closing's share of the re-engagement offset's torque (jwn x du, 0.62 /
        # 1.05 / 1.55 N m in 1st-3rd): the plan already closes the slip in time, and the
        # offset's constant push ran 1st gear's slip ahead of it, relocking early with a
        # higher excess (T50 in 1st gear: 0.8 rad/s ahead, hump 5.95 %); S1 and S2 above
        # 1st gear lag the plan without it (relock 1.51-1.53 s); past the plan the core
        # takes all of it. On the matrix, from 1.0 / 1.0 / 1.0 (74 misses): 0 / 1.0 / 0.75
        # 60, 0 / 1.0 / 0.5 60, 0 / 1.0 / 1.0 62, 0.25 / 1.0 / 0.75 65. With the excess
        # on J, not If (GearCal.close_j_q8), 1st gear's slip runs ahead less: 0.25 / 1.0 /
        # 0.75 58, 0 / 1.0 / 0.75 59, 0.125 or 0.375 / 1.0 / 0.75 59 (docs/ecu.md)
        close_du_q8={1: 64, 2: 256}.get(g.gear, 192),
        # the planned rate's rise: 1st gear's in 0.35 of close_up_steps (0.08 s of 0.23 s).
        # Its slip is the largest (S1 22 rad/s, 13 in 2nd), and the slower rise leaves less
        # time to close it: over 1st gear's matrix (v6) the humps fall 0.2-0.5 points (S2
        # 7.15 -> 6.62 %, T130 on the heavy car 5.32 -> 4.99 %), slip energy 81 J. Above
        # it the short rise lifts the humps of a strong clutch or a heavy car (T50 in 3rd
        # gear, gross: 4.31 -> 5.71 %): their closing's excess then peaks at 0.35 s
        close_up_q8=89 if g.gear == 1 else 256,
    ) for g in gears)
