"""The core's internal units (1 LSB of each, in SI): the table in :mod:`ecu.calibration`."""

from __future__ import annotations

import math

__all__ = ["ACCEL_LSB", "CLAMP_LSB_N", "CNM", "GAIN_LSB", "GRADE_LSB_RAD", "SLIP_LSB_RAD_S",
           "UNM", "WHEEL_SUM_LSB_RAD_S"]

WHEEL_SUM_LSB_RAD_S = 0.0025 / 2  # WheelSpeedFL + WheelSpeedFR raw, as one sum
ACCEL_LSB = 1e-3  # rad/s^2
UNM = 1e-6  # N m
CNM = 1e-2  # N m
GAIN_LSB = 0.1  # N m s/rad
CLAMP_LSB_N = 0.1
SLIP_LSB_RAD_S = 0.25 * math.pi / 30.0
GRADE_LSB_RAD = 1e-4
