"""ecu.friction's constants: the flywheel, the paper's Stribeck curve, the learning rate and
the hedge, each with its reason (read by :func:`ecu.calibration.calibrate` for the
feed-forward law)."""

from __future__ import annotations

from typing import Any

from ecu.units import SLIP_LSB_RAD_S, UNM

__all__ = ["friction_constants"]


def friction_constants(v: dict[str, Any], period_s: float) -> dict[str, Any]:
    """The learner's constants for vehicle data ``v`` (VehicleData as a dict) at the task
    period ``period_s``."""
    # mu(s) falls 3 (stick - slip) / (stick speed) of itself per rad/s below ~50 rad/s (0.1 %)
    stick, slip = v["clutch_mu_stick"], v["clutch_mu_slip"]
    stribeck = 3.0 * (stick - slip) / (stick * v["stribeck_speed_rad_s"])
    return dict(
        friction_rate_q8=128,  # half way to each period's estimate: swept (docs/ecu.md)
        friction_slip_min_raw=76,  # 2 rad/s: a slip clear of the lock band and its noise
        friction_if_unm=int(round(v["flywheel_inertia_kg_m2"] * SLIP_LSB_RAD_S / period_s / UNM)),
        friction_stribeck_q16=int(round(4096 * stribeck * SLIP_LSB_RAD_S * (1 << 16))),
        friction_deadband_q12=82,  # 2 %: ~5x the estimate's spread on the nominal clutch
        friction_hedge_q12=3900)  # 5 % more friction until it slips: swept (docs/ecu.md)
