"""The quasi-static acceleration: what the car would accelerate at were its driveline rigid and
its clutch locked, at each step's engine torque, wheel speed and car speed.

A re-engagement's hump is the car's acceleration above this (hil.analysis.kpi): the clutch
torque above what a locked clutch would carry. A line fitted to the locked tail after the
relock stands in for it on a measured trace, but depends on how long the tail is and on the
lock-up's own shuffle in it (``python bench/bench_hump_tail.py``); the plant knows the
quantity itself. The same bodies and forces as :mod:`plant.physics` with the shaft rigid and
no backlash:

    (Jl + Jw) dww/dt = n Tf - bt ww - rw Ft,    m dv/dt = Ft - Fres(v, grade)

with Jl the engine's and transmission's inertia at the wheels, and the wheels turning
(1 + tyre slip) times faster than the car rolls (ww rw = v (1 + s)): the rotating inertia
accelerates that much faster, ``dww/dt = (1 + s) dv/dt / rw`` (the slip's own drift is
negligible once the torque is steady). On a locked, settled run it matches the plant's
acceleration to about 0.1 % (tests/plant/test_quasi_static.py).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from plant.model import PlantModel

__all__ = ["RIGID_ACCEL", "rigid_accel_m_s2"]

#: the series name under which the runner records it
RIGID_ACCEL = "accel_rigid_m_s2"


def rigid_accel_m_s2(series: Mapping[str, np.ndarray], model: PlantModel,
                     grade_rad: float) -> np.ndarray:
    """The rigid, locked car's acceleration (m/s^2) per step of ``series`` (the runner's
    ``v_m_s``, ``omega_w_rad_s`` and ``engine_torque_nm``) in ``model``'s car on a road of
    ``grade_rad``."""
    c = model.constants
    rw = c.wheel_radius_m
    v = np.asarray(series["v_m_s"], dtype=float)
    ww = np.asarray(series["omega_w_rad_s"], dtype=float)
    tf = np.asarray(series["engine_torque_nm"], dtype=float)
    # plant.physics._resistance_n, over arrays: aero, rolling and grade
    resistance_n = (c.aero_k * v * np.abs(v)
                    + c.rolling_n * np.tanh(v / c.rolling_speed_smoothing_m_s)
                    + c.mass_kg * c.gravity_m_s2 * np.sin(grade_rad))
    rolling = np.abs(v) > c.tyre_slip_speed_floor_m_s
    spin = np.where(rolling, ww * rw / np.where(rolling, v, 1.0), 1.0)  # 1 + tyre slip
    inertia = c.locked_inertia + c.wheel_inertia
    return (c.ratio * tf - c.transmission_damping_nms_rad * ww - rw * resistance_n) / (
        rw * c.mass_kg + inertia * spin / rw)
