"""The float reference of :mod:`ecu.friction`: the friction factor learnt from the flywheel's
balance, in physical units (the back-to-back tests compare it with the integer core)."""

from __future__ import annotations

from ecu.calibration import Calibration
from ecu.friction import (
    FRICTION_SCALE_MAX_Q12,
    FRICTION_SCALE_MIN_Q12,
    FRICTION_TORQUE_MIN_UNM,
)

__all__ = ["applied_friction", "hedged_friction", "learnt_friction"]


def learnt_friction(c: Calibration, friction: float, tf_nm: float, dwe_rad_s2: float,
                    clamp_n: float, slip_prev_raw: int, slip_raw: int) -> float:
    """The next factor mu_c / mu_true from last period's mean engine torque ``tf_nm``, engine
    acceleration ``dwe_rad_s2`` and mean measured clamp ``clamp_n``: ``friction_rate_q8`` of
    the way to the period's estimate, the clamp over the clamp the torque needs."""
    carried = tf_nm - c.vehicle["flywheel_inertia_kg_m2"] * dwe_rad_s2
    if c.friction_rate_q8 <= 0 or clamp_n <= 0 or abs(carried) * 1e6 < FRICTION_TORQUE_MIN_UNM:
        return friction
    kinetic = 1.0 + abs(slip_prev_raw) * c.friction_stribeck_q16 / 65536.0 / 4096.0
    needed = abs(carried) / (c.mu_c_milli / 1000.0 * c.vehicle["clutch_radius_m"]) * kinetic
    low_bound, high_bound = FRICTION_SCALE_MIN_Q12 / 4096, FRICTION_SCALE_MAX_Q12 / 4096
    estimate = min(max(clamp_n / needed, low_bound), high_bound)
    low, band = c.friction_slip_min_raw, c.lock_slip_raw
    slipping = (min(slip_prev_raw, slip_raw) >= low and carried > 0) or \
        (max(slip_prev_raw, slip_raw) <= -low and carried < 0)
    stuck = max(abs(slip_prev_raw), abs(slip_raw)) <= band
    if not (slipping or (stuck and estimate < friction)):
        return friction
    step = (estimate - friction) * c.friction_rate_q8 / 256.0
    return min(max(friction + step, low_bound), high_bound)


def applied_friction(c: Calibration, friction: float) -> float:
    """The factor less the deadband towards 1 (:func:`ecu.friction.scaled_clamp`)."""
    band = c.friction_deadband_q12 / 4096.0
    if abs(friction - 1.0) <= band:
        return 1.0
    return friction - band if friction > 1.0 else friction + band


def hedged_friction(c: Calibration, friction: float, slipped: bool) -> float:
    """The factor an event's clamp uses (:func:`ecu.friction.hedged`)."""
    if slipped or c.friction_rate_q8 <= 0:
        return friction
    return min(max(friction * c.friction_hedge_q12 / 4096, FRICTION_SCALE_MIN_Q12 / 4096),
               FRICTION_SCALE_MAX_Q12 / 4096)
