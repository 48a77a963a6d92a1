"""Every physical parameter of the driveline plant, chosen once, in one place.

Values from the paper (Mashadi & Badrykoohi 2015, Tables 1 and 2; VW Jetta 1.6 L after
Northcote) are marked ``paper``. Every other value is our choice; its comment is the one-line
justification. Units are SI unless a name says otherwise; angles of the transmission are on the
*wheel side* of the overall ratio ``n`` (the paper's θt), as in Eq. 2.

Limits: one equivalent friction surface for the clutch (SPEC §2), both driven wheels identical
(the plant reports left and right wheel speed, but they are one state), no engine torque
dynamics (the paper ramps engine torque directly; a lag would blur its 0.1 s ramps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

__all__ = ["DrivelineParams", "GEAR_RATIOS", "default_params"]

#: Overall ratios (gearbox x final drive) for gears 1-3, paper Table 2.
GEAR_RATIOS: dict[int, float] = {1: 12.98, 2: 7.65, 3: 5.16}


@dataclass(frozen=True)
class DrivelineParams:
    """Parameters of the full nonlinear driveline (SPEC §2). Frozen: derive variants with
    :func:`dataclasses.replace` or :meth:`with_overrides`."""

    # --- vehicle, paper Table 2 -------------------------------------------------------------
    mass_kg: float = 1400.0  # paper
    wheel_radius_m: float = 0.32  # paper (rw)
    wheel_inertia_kg_m2: float = 1.00  # paper (Iw, per driven wheel)
    drag_coefficient: float = 0.3  # paper (Cd)
    frontal_area_m2: float = 2.2  # paper (A)
    rolling_coefficient: float = 0.0136  # paper (fR)
    flywheel_inertia_kg_m2: float = 0.17  # paper (If, engine + flywheel)
    transmission_inertia_kg_m2: float = 0.01  # paper (It, wheel side of the ratio)
    shaft_stiffness_nm_rad: float = 6420.0  # paper (ks, both driveshafts together)
    shaft_damping_nms_rad: float = 90.0  # paper (cs)
    backlash_total_rad: float = 0.0785  # paper (2*alpha, the whole gap)
    gear_ratios: dict[int, float] = field(default_factory=lambda: dict(GEAR_RATIOS))  # paper

    # --- clutch friction, paper Table 1 -----------------------------------------------------
    mu_slip: float = 0.24  # paper (fslip, Coulomb level)
    mu_stick: float = 0.30  # paper (fstick, breakaway level)
    stribeck_speed_rad_s: float = 600.0  # paper value 600; unit is ours: rad/s, because in rpm
    # the mu-slope at low slip, reflected through n^2 in 1st gear, exceeds cs and the plant
    # judders at the shaft's 130 Hz mode, which no figure of the paper shows.
    mu_viscous_s_rad: float = 0.0  # paper (fv)

    # --- not in the paper: our choices --------------------------------------------------------
    air_density_kg_m3: float = 1.225  # ISA sea level, 15 degC.
    gravity_m_s2: float = 9.81  # standard gravity, rounded as in most vehicle texts.
    clutch_radius_m: float = 0.17  # two faces of a 200 mm disc (mean radius 85 mm) lumped into
    # the paper's single equivalent surface.
    clamp_force_max_n: float = 4000.0  # diaphragm-spring clamp of a 1.6 L car: static capacity
    # 0.30*4000*0.17 = 204 Nm, 1.36x the engine's 150 Nm, a usual reserve.
    transmission_damping_nms_rad: float = 0.5  # bt, wheel side: ~1 % of wheel torque churning
    # loss at 15 rad/s; small beside cs so the paper's shuffle damping is kept.
    driven_axle_load_fraction: float = 0.60  # front-drive Jetta: ~60 % of static weight on front.
    tyre_b: float = 10.0  # Pacejka magic formula, "dry tarmac" textbook set (B, C, D=mu*Fz, E).
    tyre_c: float = 1.9
    tyre_mu: float = 1.0
    tyre_e: float = 0.97
    tyre_slip_speed_floor_m_s: float = 0.5  # slip denominator floor: keeps S finite at standstill.
    rolling_speed_smoothing_m_s: float = 0.1  # rolling force ramps in over 0.1 m/s: no step at 0.
    engine_torque_max_nm: float = 150.0  # VW 1.6 L (EA111) peak torque ~148 Nm.
    engine_drag_torque_nm: float = -10.0  # closed-throttle drag; SPEC §5's coasting S2 start.
    engine_idle_rpm: float = 800.0  # usual petrol idle.
    engine_rev_limit_rpm: float = 6500.0  # fuel cut above this speed.
    actuator_tau_s: float = 0.02  # electro-mechanical AMT clutch actuator, 10-30 ms typical;
    # the paper's T = 0.1 s is its worst case and is set per scenario.
    actuator_rate_n_s: float = 100000.0  # full clamp range in 40 ms: the paper assumes an
    # actuator faster than the driveline (§5.1); at 40 kN/s a tip-out's release comes too late.
    step_s: float = 0.001  # plant step: 1 ms, 10x the ECU rate and ~8 steps per period of the
    # fastest mode (transmission on its shaft, ~130 Hz while the clutch slips).

    def ratio(self, gear: int) -> float:
        """Overall ratio n for ``gear`` (1-3)."""
        try:
            return self.gear_ratios[gear]
        except KeyError:
            known = ", ".join(str(g) for g in sorted(self.gear_ratios))
            raise ValueError(f"gear {gear!r}: expected one of {known}") from None

    @property
    def backlash_half_rad(self) -> float:
        """alpha in Eq. 11: half the total gap."""
        return 0.5 * self.backlash_total_rad

    @property
    def driven_axle_load_n(self) -> float:
        """Fz of the driven axle (both tyres), static."""
        return self.driven_axle_load_fraction * self.mass_kg * self.gravity_m_s2

    @property
    def vehicle_inertia_kg_m2(self) -> float:
        """Ic = 2*Iw + m*rw^2 (Eq. 16): the vehicle seen from the wheel axle."""
        return 2.0 * self.wheel_inertia_kg_m2 + self.mass_kg * self.wheel_radius_m**2

    @property
    def clutch_capacity_max_nm(self) -> float:
        """Static torque capacity at full clamp."""
        return self.mu_stick * self.clamp_force_max_n * self.clutch_radius_m

    @property
    def engine_rev_limit_rad_s(self) -> float:
        return self.engine_rev_limit_rpm * math.pi / 30.0

    def with_overrides(self, **changes: Any) -> DrivelineParams:
        """A copy with some fields changed; unknown names raise ``ValueError``."""
        known = set(self.__dataclass_fields__)
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ValueError(f"unknown plant parameter(s) {', '.join(unknown)}")
        return replace(self, **changes)


def default_params() -> DrivelineParams:
    """The VW Jetta 1.6 L of the paper with our choices for what it omits."""
    return DrivelineParams()
