"""Physics sanity of the full nonlinear plant (SPEC §2)."""

import dataclasses
import math

import numpy as np
import pytest

from plant.design_model import design_model
from plant.params import default_params
from plant.physics import (
    PlantInputs,
    PlantModel,
    magic_formula_force_n,
    step,
    stribeck_mu,
)
from plant.trim import trimmed_state

P = default_params()


def ramp(t: float, t0: float = 0.2, lo: float = 10.0, hi: float = 90.0, dur: float = 0.1):
    return lo + (hi - lo) * min(max((t - t0) / dur, 0.0), 1.0)


def simulate(model, st, seconds, torque, clamp=None):
    clamp = P.clamp_force_max_n if clamp is None else clamp
    out = []
    for k in range(int(round(seconds / model.step_s))):
        t = k * model.step_s
        c = clamp(t) if callable(clamp) else clamp
        st, tr = step(st, PlantInputs(torque(t), c), model)
        out.append((st, tr))
    return out


class TestLockedDriveline:
    def test_steady_acceleration_step_matches_design_model_dc_gain(self):
        for gear in (1, 2, 3):
            model = PlantModel(P, gear, backlash=False)
            st0 = trimmed_state(model, 1500, 10.0)
            run = simulate(model, st0, 2.5, ramp)
            acc = np.array([tr.accel_m_s2 for _, tr in run])
            wheel_acc_step = (acc[-300:].mean() - acc[:150].mean()) / P.wheel_radius_m
            expected = design_model(P, gear).dc_gain_engine * 80.0
            # aero and bt grow with speed over the run; they account for < 2 %
            assert wheel_acc_step == pytest.approx(expected, rel=0.02)

    def test_tip_in_rings_at_design_model_frequency(self):
        for gear in (1, 2, 3):
            model = PlantModel(P, gear, backlash=False)
            run = simulate(model, trimmed_state(model, 1500, 10.0), 2.5, ramp)
            acc = np.array([tr.accel_m_s2 for _, tr in run])
            t = np.arange(acc.size) * model.step_s
            # upward crossings of a one-period moving average (it removes the shuffle and keeps
            # the slow fall of acceleration with speed, which would bias a fixed level)
            f_design = design_model(P, gear).damped_frequency_hz
            width = int(round(1.0 / (f_design * model.step_s)))
            trend = np.convolve(acc, np.ones(width) / width, mode="same")
            sel = (t > 0.3 + 0.5 / f_design) & (t < 0.3 + 4.0 / f_design)
            dev = (acc - trend)[sel]
            up = np.nonzero((dev[:-1] < 0) & (dev[1:] >= 0))[0]
            assert up.size >= 3
            f = 1.0 / np.mean(np.diff(t[sel][up]))
            assert f == pytest.approx(f_design, rel=0.10)

    def test_higher_gears_ring_faster_with_smaller_amplitude(self):
        amplitudes = []
        for gear in (1, 2, 3):
            model = PlantModel(P, gear)
            run = simulate(model, trimmed_state(model, 1500, 10.0), 2.5, ramp)
            acc = np.array([tr.accel_m_s2 for _, tr in run])
            amplitudes.append(acc.max() - acc[-300:].mean())
        assert amplitudes[0] > amplitudes[1] > amplitudes[2] > 0.0

    def test_trimmed_state_is_steady(self):
        model = PlantModel(P, 1)
        run = simulate(model, trimmed_state(model, 1500, 10.0), 0.5, lambda t: 10.0)
        acc = np.array([tr.accel_m_s2 for _, tr in run])
        assert np.ptp(acc) < 1e-3  # m/s^2 over 0.5 s: no shuffle to settle first


class TestEnergy:
    def test_energy_balance_with_losses_switched_off(self):
        """Engine work = kinetic + spring energy + tyre-slip loss, to 0.1 %, when shaft damping,
        transmission loss, aero and rolling are zero (backward-Euler tyre, midpoint spring)."""
        lossless = dataclasses.replace(P, shaft_damping_nms_rad=0.0,
                                       transmission_damping_nms_rad=0.0, drag_coefficient=0.0,
                                       rolling_coefficient=0.0)
        model = PlantModel(lossless, 1, backlash=False)
        st = trimmed_state(model, 1500, 10.0)

        def energy(s):
            kin = 0.5 * (lossless.flywheel_inertia_kg_m2 * s.omega_e_rad_s**2
                         + lossless.transmission_inertia_kg_m2 * s.omega_t_rad_s**2
                         + 2 * lossless.wheel_inertia_kg_m2 * s.omega_w_rad_s**2
                         + lossless.mass_kg * s.v_m_s**2)
            return kin + 0.5 * lossless.shaft_stiffness_nm_rad * s.shaft_twist_rad**2

        e0 = energy(st)
        work = tyre_loss = 0.0
        prev = st
        for k in range(2000):
            tq = ramp(k * model.step_s)
            st, tr = step(prev, PlantInputs(tq, lossless.clamp_force_max_n), model)
            work += tq * 0.5 * (prev.omega_e_rad_s + st.omega_e_rad_s) * model.step_s
            tyre_loss += tr.tyre_loss_w * model.step_s
            prev = st
        gained = energy(st) - e0
        assert work > 1000.0
        assert gained + tyre_loss == pytest.approx(work, rel=1e-3)


class TestBacklash:
    def test_no_shaft_torque_inside_the_gap_and_the_gap_is_crossed(self):
        model = PlantModel(P, 1)
        st0 = trimmed_state(model, 1500, -10.0)
        assert st0.shaft_twist_rad < -model.alpha_rad  # coasting: on the coast flank
        run = simulate(model, st0, 1.5, lambda t: ramp(t, lo=-10.0, hi=70.0))
        twists = np.array([s.shaft_twist_rad for s, _ in run])
        torques = np.array([tr.shaft_torque_nm for _, tr in run])
        contact = np.array([tr.backlash_contact for _, tr in run])
        assert twists.max() > model.alpha_rad  # reached the drive flank
        assert np.all(torques[contact == 0] == 0.0)
        assert np.any(contact == 0)
        inside = np.abs(twists) < 0.9 * model.alpha_rad
        assert np.all(torques[inside] == 0.0)

    def test_contact_torque_never_pulls(self):
        model = PlantModel(P, 1)
        run = simulate(model, trimmed_state(model, 2500, 90.0), 1.5,
                       lambda t: ramp(t, lo=90.0, hi=10.0))
        for _, tr in run:
            assert tr.shaft_torque_nm * tr.backlash_contact >= 0.0


class TestClutch:
    def test_below_capacity_the_clutch_transmits_engine_torque_without_slip(self):
        model = PlantModel(P, 1)
        clamp = 160.0 / (P.mu_stick * P.clutch_radius_m)  # static capacity 160 Nm > 90 Nm
        run = simulate(model, trimmed_state(model, 1500, 10.0), 2.0, ramp, clamp)
        assert all(s.locked for s, _ in run)
        assert all(tr.slip_rad_s == 0.0 for _, tr in run)

    def test_above_capacity_it_slips_with_kinetic_torque(self):
        model = PlantModel(P, 1)
        clamp = 60.0 / (P.mu_stick * P.clutch_radius_m)  # static capacity 60 Nm < 90 Nm
        st = trimmed_state(model, 1500, 10.0)
        slipped = 0
        for k in range(1500):
            prev = st
            st, tr = step(prev, PlantInputs(ramp(k * model.step_s), clamp), model)
            if not st.locked and not prev.locked:
                slip0 = prev.omega_e_rad_s - model.ratio * prev.omega_t_rad_s
                expected = stribeck_mu(slip0, P) * st.clamp_force_n * P.clutch_radius_m
                assert tr.clutch_torque_nm == pytest.approx(math.copysign(expected, slip0))
                slipped += 1
        assert slipped > 500
        assert st.omega_e_rad_s > model.ratio * st.omega_t_rad_s  # engine runs ahead

    def test_relocks_and_stays_locked_when_clamp_returns(self):
        model = PlantModel(P, 1)

        def clamp(t):
            return 1500.0 if t < 0.8 else P.clamp_force_max_n

        run = simulate(model, trimmed_state(model, 1500, 10.0), 2.5, ramp, clamp)
        locked = [s.locked for s, _ in run]
        changes = sum(a != b for a, b in zip(locked, locked[1:], strict=False))
        assert not all(locked)
        assert locked[-1]
        assert changes == 2  # unlock once, lock once: no chatter
        assert run[-1][1].slip_rad_s == 0.0

    def test_stribeck_curve_falls_from_stick_to_slip_level(self):
        assert stribeck_mu(0.0, P) == pytest.approx(P.mu_stick)
        assert stribeck_mu(1e5, P) == pytest.approx(P.mu_slip)
        assert stribeck_mu(100.0, P) < stribeck_mu(10.0, P) < stribeck_mu(0.0, P)


class TestTyre:
    def test_force_rises_with_slip_then_saturates(self):
        fz = P.driven_axle_load_n
        slips = np.linspace(0.0, 1.0, 1001)
        forces = np.array([magic_formula_force_n(s, fz, P) for s in slips])
        k_peak = int(np.argmax(forces))
        assert 0.05 < slips[k_peak] < 0.3
        assert np.all(np.diff(forces[: k_peak + 1]) > 0.0)
        assert forces[k_peak] == pytest.approx(P.tyre_mu * fz, rel=0.01)
        assert forces[-1] > 0.5 * forces[k_peak]  # saturates, does not collapse
        f_back = magic_formula_force_n(-0.1, fz, P)
        assert f_back == pytest.approx(-magic_formula_force_n(0.1, fz, P))


class TestActuator:
    def test_small_step_reaches_63_percent_after_one_time_constant(self):
        model = PlantModel(P, 1, actuator_tau_s=0.05)
        st = trimmed_state(model, 1500, 10.0)
        target = P.clamp_force_max_n - 400.0
        for _ in range(50):  # 50 ms = tau
            st, _ = step(st, PlantInputs(10.0, target), model)
        frac = (P.clamp_force_max_n - st.clamp_force_n) / 400.0
        assert frac == pytest.approx(1.0 - math.exp(-1.0), abs=0.005)

    def test_large_step_is_rate_limited_and_range_limited(self):
        model = PlantModel(P, 1, actuator_tau_s=0.001)
        st = trimmed_state(model, 1500, 10.0)
        st, _ = step(st, PlantInputs(10.0, -5000.0), model)
        assert st.clamp_force_n == pytest.approx(P.clamp_force_max_n - P.actuator_rate_n_s * 1e-3)
        for _ in range(200):
            st, _ = step(st, PlantInputs(10.0, -5000.0), model)
        assert st.clamp_force_n == pytest.approx(0.0, abs=1e-9)
