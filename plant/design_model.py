"""The paper's two-inertia design model (SPEC §3, Eqs. 13-19 and 24-32), computed, never typed in.

Engine+flywheel If and the vehicle Ic = 2*Iw + m*rw^2 (Eq. 16) joined through the ratio n by the
shaft (ks, cs); no clutch dynamics, backlash, tyre slip or It. State (Eqs. 26-28)
X1 = theta_f/n - theta_w (shaft twist, rad), X2 = omega_w, X3 = omega_f (rad/s); inputs
[Tf, Tt] in N m (engine torque, load torque resisting motion); output y = wheel angular
acceleration (rad/s^2). y/Tt is negative: load torque decelerates (the paper prints it positive).

Limits: linear, locked clutch, driveline always in contact; the load torque Tt is an input here
(the ECU estimates it from wheel speed and grade).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from plant.params import DrivelineParams

__all__ = ["DesignModel", "design_model"]


@dataclass(frozen=True)
class DesignModel:
    """Numbers a calibration engineer asks of the linear model in one gear."""

    gear: int
    ratio: float
    ic_kg_m2: float
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    tf_engine: tuple[list[float], list[float]]  # y/Tf (num, den), highest power first
    tf_load: tuple[list[float], list[float]]  # y/Tt
    dc_gain_engine: float  # (rad/s^2)/(N m)
    dc_gain_load: float  # (rad/s^2)/(N m), negative
    natural_frequency_hz: float  # undamped
    damped_frequency_hz: float
    damping_ratio: float

    def as_dict(self) -> dict[str, object]:
        """JSON-ready summary (the ``hil model --json`` keys)."""
        return {
            "gear": self.gear,
            "ratio": self.ratio,
            "ic_kg_m2": self.ic_kg_m2,
            "tf_engine": {"num": self.tf_engine[0], "den": self.tf_engine[1]},
            "tf_load": {"num": self.tf_load[0], "den": self.tf_load[1]},
            "dc_gain_engine": self.dc_gain_engine,
            "dc_gain_load": self.dc_gain_load,
            "natural_frequency_hz": self.natural_frequency_hz,
            "damped_frequency_hz": self.damped_frequency_hz,
            "damping_ratio": self.damping_ratio,
        }


def _strip_rigid_body_pole(num: np.ndarray, den: np.ndarray) -> tuple[list[float], list[float]]:
    """y = s*omega_w: the model's free rigid-body pole at s = 0 cancels a zero at s = 0.
    Divide both by s (their constant terms are zero to rounding) and normalise den to monic."""
    num = np.atleast_1d(np.squeeze(num)).astype(float)
    den = np.atleast_1d(np.squeeze(den)).astype(float)
    scale = max(abs(den[-2]), 1.0)
    if abs(den[-1]) < 1e-9 * scale and abs(num[-1]) < 1e-9 * max(np.max(np.abs(num)), 1.0):
        num, den = num[:-1], den[:-1]
    num = np.trim_zeros(num, "f")
    lead = den[0]
    return [float(x) for x in num / lead], [float(x) for x in den / lead]


def design_model(params: DrivelineParams, gear: int) -> DesignModel:
    """State space and transfer functions of Eqs. 24-30 for ``gear``."""
    n = params.ratio(gear)
    ks = params.shaft_stiffness_nm_rad
    cs = params.shaft_damping_nms_rad
    jf = params.flywheel_inertia_kg_m2
    ic = params.vehicle_inertia_kg_m2
    a = np.array([
        [0.0, -1.0, 1.0 / n],
        [ks / ic, -cs / ic, cs / (n * ic)],
        [-ks / (n * jf), cs / (n * jf), -cs / (n * n * jf)],
    ])
    b = np.array([[0.0, 0.0], [0.0, -1.0 / ic], [1.0 / jf, 0.0]])
    c = a[1:2, :].copy()  # y = dX2/dt = A[1] x + B[1] u
    d = b[1:2, :].copy()
    tfs = []
    for k in range(2):
        num, den = signal.ss2tf(a, b, c, d, input=k)
        tfs.append(_strip_rigid_body_pole(num, den))
    (num_e, den_e), (num_l, den_l) = tfs
    dc_e = num_e[-1] / den_e[-1]
    dc_l = num_l[-1] / den_l[-1]
    wn = math.sqrt(den_e[-1])
    zeta = den_e[-2] / (2.0 * wn)
    return DesignModel(
        gear=gear, ratio=n, ic_kg_m2=ic, a=a, b=b, c=c, d=d,
        tf_engine=(num_e, den_e), tf_load=(num_l, den_l),
        dc_gain_engine=dc_e, dc_gain_load=dc_l,
        natural_frequency_hz=wn / (2.0 * math.pi),
        damped_frequency_hz=wn * math.sqrt(max(1.0 - zeta * zeta, 0.0)) / (2.0 * math.pi),
        damping_ratio=zeta,
    )
