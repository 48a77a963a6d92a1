"""One gear's plant model: the parameters, and the flat constants a step reads.

:class:`PlantModel` is what callers build (parameters, gear, the run's tolerances);
:class:`StepConstants` is every number :func:`plant.physics.step` reads, flat, under the
:class:`~plant.params.DrivelineParams` names, so the same physics source runs in Python and
compiled (:mod:`plant.compiled`).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import NamedTuple

from plant.params import DrivelineParams

__all__ = ["PlantModel", "StepConstants"]


class StepConstants(NamedTuple):
    """Every number a step reads, flat: the parameters under their :class:`DrivelineParams`
    names (so the public formulas below take either) and the constants derived for one gear.
    A flat record of floats is what a compiler can take (:mod:`plant.compiled`)."""

    step_s: float
    ratio: float
    alpha_rad: float
    mu_scale: float
    lag_factor: float
    rate_step_n: float
    locked_inertia: float
    wheel_inertia: float
    aero_k: float
    rolling_n: float
    fz_n: float
    engine_rev_limit_rad_s: float
    mass_kg: float
    wheel_radius_m: float
    flywheel_inertia_kg_m2: float
    transmission_inertia_kg_m2: float
    transmission_damping_nms_rad: float
    shaft_stiffness_nm_rad: float
    shaft_damping_nms_rad: float
    mu_slip: float
    mu_stick: float
    stribeck_speed_rad_s: float
    mu_viscous_s_rad: float
    clutch_radius_m: float
    clamp_force_max_n: float
    tyre_b: float
    tyre_c: float
    tyre_mu: float
    tyre_e: float
    tyre_slip_speed_floor_m_s: float
    rolling_speed_smoothing_m_s: float
    gravity_m_s2: float
    engine_drag_torque_nm: float
    engine_torque_max_nm: float


class PlantModel:
    """Parameters for one gear, with the constants the step needs precomputed
    (:attr:`constants`)."""

    def __init__(self, params: DrivelineParams, gear: int, *, backlash: bool = True,
                 mu_scale: float = 1.0, actuator_tau_s: float | None = None,
                 mass_kg: float | None = None, tyre_stiffness_scale: float = 1.0) -> None:
        if mass_kg is not None or tyre_stiffness_scale != 1.0:  # the car, not the nominal one
            params = replace(params, mass_kg=params.mass_kg if mass_kg is None else mass_kg,
                             tyre_b=params.tyre_b * tyre_stiffness_scale)  # B scales BCD
        self.params = params
        self.gear = gear
        self.ratio = params.ratio(gear)
        self.step_s = params.step_s
        self.alpha_rad = params.backlash_half_rad if backlash else 0.0
        self.mu_scale = mu_scale
        self.actuator_tau_s = params.actuator_tau_s if actuator_tau_s is None else actuator_tau_s
        if self.actuator_tau_s < 0.0:
            raise ValueError(f"actuator_tau_s {self.actuator_tau_s}: expected >= 0")
        h = self.step_s
        self.lag_factor = 1.0 if self.actuator_tau_s == 0.0 else (
            1.0 - math.exp(-h / self.actuator_tau_s))
        self.rate_step_n = params.actuator_rate_n_s * h
        self.locked_inertia = params.flywheel_inertia_kg_m2 * self.ratio**2 + \
            params.transmission_inertia_kg_m2
        self.wheel_inertia = 2.0 * params.wheel_inertia_kg_m2
        self.aero_k = 0.5 * params.drag_coefficient * params.frontal_area_m2 * \
            params.air_density_kg_m3
        self.rolling_n = params.rolling_coefficient * params.mass_kg * params.gravity_m_s2
        self.fz_n = params.driven_axle_load_n
        self.constants = StepConstants(**{
            name: float(getattr(self, name) if hasattr(self, name) else getattr(params, name))
            for name in StepConstants._fields})
