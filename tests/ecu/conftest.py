"""A vehicle as a calibration engineer would type it in (the paper's Jetta), for ECU tests that
must not depend on the plant package."""

import pytest

from ecu.calibration import VehicleData, calibrate

JETTA = VehicleData(
    flywheel_inertia_kg_m2=0.17, wheel_inertia_kg_m2=1.0, mass_kg=1400.0, wheel_radius_m=0.32,
    rolling_coefficient=0.0136, drag_coefficient=0.3, frontal_area_m2=2.2,
    air_density_kg_m3=1.225, gravity_m_s2=9.81, gear_ratios={1: 12.98, 2: 7.65, 3: 5.16},
    clutch_radius_m=0.17, clamp_force_max_n=4000.0, clutch_mu_stick=0.30, clutch_mu_slip=0.24,
    stribeck_speed_rad_s=600.0)


@pytest.fixture
def vehicle():
    return JETTA


@pytest.fixture
def cal():
    return calibrate(JETTA, 0.010, schedule="constant")


@pytest.fixture
def cal_paper():
    return calibrate(JETTA, 0.010, schedule="paper")
