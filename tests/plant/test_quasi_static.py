"""The rigid car's acceleration (plant/quasi_static.py): what the car accelerates at once its
driveline has settled with the clutch locked, so a re-engagement's hump can be read against
it whatever the run's length."""

from __future__ import annotations

import numpy as np
import pytest

from plant.quasi_static import RIGID_ACCEL, rigid_accel_m_s2
from plant.runner import PlantRunner
from plant.scenario import load_scenario

FULL_CLAMP_N = 4000.0  # the clutch held locked through the tip-in: the open-loop car


def _locked_run(**model):
    runner = PlantRunner(load_scenario("tip-in").with_overrides(duration_s=3.0),
                         compiled=False, **model)
    while not runner.done:
        runner.advance(FULL_CLAMP_N, 100)
    return runner.arrays()


@pytest.mark.parametrize("model", [{}, {"mass_kg": 1850.0}, {"tyre_stiffness_scale": 0.8}])
def test_a_locked_settled_car_accelerates_as_the_rigid_one(model):
    """Before the tip-in and once its shuffle has died, the plant's acceleration and the rigid
    car's agree to 0.1 % of the acceleration (the shaft's twist and the tyre's slip settled)."""
    arrays = _locked_run(**model)
    t, a, rigid = arrays["t_s"], arrays["accel_m_s2"], arrays[RIGID_ACCEL]
    before, settled = t < 0.5, t > 2.5
    assert np.max(np.abs((a - rigid)[before])) < 1e-3 * np.max(np.abs(a[before]))
    assert abs(float(np.mean((a - rigid)[settled]))) < 1e-3 * float(np.mean(a[settled]))


def test_the_shuffle_swings_about_the_rigid_car():
    """Right after the tip-in the locked driveline shuffles: the plant's acceleration swings
    well above and below the rigid car's, which follows the engine torque smoothly."""
    arrays = _locked_run()
    t, a, rigid = arrays["t_s"], arrays["accel_m_s2"], arrays[RIGID_ACCEL]
    window = (t > 0.65) & (t < 1.2)  # after the engine torque's 0.1 s ramp
    swing = (a - rigid)[window]
    assert swing.max() > 0.5 and swing.min() < -0.5
    assert np.max(np.abs(np.diff(rigid[window]))) < 1e-3  # no shuffle in it (per 1 ms step)


def test_a_heavier_car_uphill_accelerates_less():
    arrays = _locked_run()
    base = rigid_accel_m_s2(arrays, PlantRunner(load_scenario("tip-in")).model, 0.0)
    heavy = rigid_accel_m_s2(arrays, PlantRunner(load_scenario("tip-in"), mass_kg=1850.0).model,
                             0.0)
    uphill = rigid_accel_m_s2(arrays, PlantRunner(load_scenario("tip-in")).model, 0.05)
    assert np.all(heavy < base) and np.all(uphill < base)
    assert float(np.mean(base - uphill)) == pytest.approx(9.81 * np.sin(0.05) / 1.2, rel=0.15)
