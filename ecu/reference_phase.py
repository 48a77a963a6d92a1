"""The float twin's length of an event's control phase (:func:`ecu.controller.control_steps_for`
in physical units), for :mod:`ecu.reference`."""

from __future__ import annotations

from ecu.calibration import Calibration
from ecu.modes import TIP_OUT

__all__ = ["control_periods"]


def control_periods(cal: Calibration, event_mode: int, torque_step_nm: float) -> int:
    """Periods of control before re-engaging: ``control_steps``, a period fewer per
    ``control_cnm_per_step`` of a tip-in's engine torque step (N m) above the knee, at least
    ``control_min_steps``."""
    if cal.control_cnm_per_step <= 0 or event_mode == TIP_OUT:
        return cal.control_steps
    excess_cnm = max(0.0, torque_step_nm * 100.0 - cal.control_knee_cnm)
    shortest = min(cal.control_min_steps, cal.control_steps)
    return max(shortest, cal.control_steps - int(excess_cnm // cal.control_cnm_per_step))
