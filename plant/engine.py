"""The engine's torque map: accelerator pedal and speed to engine torque, and back.

Deliberately simple (the paper drives engine torque directly): torque is linear in pedal between
closed-throttle drag and full load, cut to drag above the rev limit. Linear so that a scenario's
torque ramp (paper: 10 -> 90 Nm in 0.1 s) is exactly a pedal ramp, which is what the ECU sees.
"""

from __future__ import annotations

from plant.params import DrivelineParams
from plant.physics import StepConstants

__all__ = ["pedal_for_torque_pct", "torque_from_pedal_nm"]


def torque_from_pedal_nm(pedal_pct: float, p: DrivelineParams | StepConstants) -> float:
    """Engine torque (N m) for a pedal position in % (clamped to 0-100); ``p`` either record
    (the compiled plant calls it with the flat constants)."""
    pedal = min(max(pedal_pct, 0.0), 100.0)
    return p.engine_drag_torque_nm + pedal / 100.0 * (p.engine_torque_max_nm
                                                      - p.engine_drag_torque_nm)


def pedal_for_torque_pct(torque_nm: float, p: DrivelineParams) -> float:
    """Inverse of :func:`torque_from_pedal_nm`; raises ``ValueError`` outside the map."""
    lo, hi = p.engine_drag_torque_nm, p.engine_torque_max_nm
    if not lo <= torque_nm <= hi:
        raise ValueError(f"engine torque {torque_nm} Nm: expected {lo} to {hi} Nm")
    return 100.0 * (torque_nm - lo) / (hi - lo)
