"""The ECU's calibration data taken from the plant's parameters: the one place the harness
joins the two (the ECU never imports the plant)."""

from __future__ import annotations

from ecu.calibration import VehicleData
from plant.params import DrivelineParams

__all__ = ["vehicle_data"]


def vehicle_data(p: DrivelineParams) -> VehicleData:
    """What a calibration engineer would read off the vehicle's data sheet."""
    return VehicleData(
        flywheel_inertia_kg_m2=p.flywheel_inertia_kg_m2, wheel_inertia_kg_m2=p.wheel_inertia_kg_m2,
        mass_kg=p.mass_kg, wheel_radius_m=p.wheel_radius_m,
        rolling_coefficient=p.rolling_coefficient, drag_coefficient=p.drag_coefficient,
        frontal_area_m2=p.frontal_area_m2, air_density_kg_m3=p.air_density_kg_m3,
        gravity_m_s2=p.gravity_m_s2, gear_ratios=dict(p.gear_ratios),
        clutch_radius_m=p.clutch_radius_m, clamp_force_max_n=p.clamp_force_max_n,
        clutch_mu_stick=p.mu_stick, clutch_mu_slip=p.mu_slip,
        stribeck_speed_rad_s=p.stribeck_speed_rad_s)
