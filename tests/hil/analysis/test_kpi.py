"""KPI definitions on signals whose answer is known in closed form."""

import math

import numpy as np
import pytest

from hil.analysis.kpi import TIP_IN_WINDOW_S, compute_kpis

DT = 0.001
T = np.arange(0.0, 3.0, DT)
EVENT = 0.5


def damped_step(zeta=0.1, f_hz=2.5, a0=0.0, a1=2.0):
    wn = 2 * math.pi * f_hz
    wd = wn * math.sqrt(1 - zeta**2)
    tau = np.clip(T - EVENT, 0.0, None)
    resp = 1 - np.exp(-zeta * wn * tau) * (np.cos(wd * tau) + zeta * wn / wd * np.sin(wd * tau))
    return a0 + (a1 - a0) * resp


def test_second_order_step_overshoot_peak_time_and_frequency():
    zeta, f = 0.2, 2.5
    k = compute_kpis(T, damped_step(zeta, f), EVENT)
    expected_os = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    wd = 2 * math.pi * f * math.sqrt(1 - zeta**2)
    assert k["overshoot_pct"] == pytest.approx(expected_os, abs=0.5)
    assert k["t_peak_s"] == pytest.approx(math.pi / wd, abs=2 * DT)
    assert k["oscillation_hz"] == pytest.approx(f * math.sqrt(1 - zeta**2), rel=0.01)
    # the envelope exp(-zeta wn t)/sqrt(1 - zeta^2) drops below 5 % at t = 0.96 s
    assert 0.75 < k["settling_s"] < 0.97


def test_tip_out_overshoot_is_measured_downwards():
    k = compute_kpis(T, damped_step(0.2, 2.5, a0=2.0, a1=0.1), EVENT)
    assert k["overshoot_pct"] == pytest.approx(100 * math.exp(-math.pi * 0.2 / math.sqrt(0.96)),
                                               abs=0.5)


def test_first_order_response_has_no_overshoot_and_null_peak():
    a = 2.0 * (1 - np.exp(-np.clip(T - EVENT, 0, None) / 0.1))
    k = compute_kpis(T, a, EVENT)
    assert k["overshoot_pct"] == 0.0
    assert k["t_peak_s"] is None
    assert k["oscillation_hz"] is None
    assert k["settling_s"] == pytest.approx(0.1 * math.log(20), abs=0.01)


def _plateau(top_s: float, later_hump: float) -> np.ndarray:
    """A fast rise to a plateau 5 % over a_final whose top (+0.2 % of the step) is at
    ``top_s`` after the event, drifting down 0.5 % by 0.8 s; then ``later_hump`` m/s^2 more
    at 1.0 s, and the car settling 5 % lower by the end."""
    tau = np.clip(T - EVENT, 0.0, None)
    rise = 2.1 * (1 - np.exp(-tau / 0.05))
    top = 0.004 * np.exp(-(((tau - top_s) / 0.15) ** 2)) - 0.0125 * np.clip(tau - 0.3, 0, 0.5)
    hump = later_hump * np.exp(-(((tau - 1.0) / 0.1) ** 2))
    settle = -0.1 * np.clip((tau - 1.2) / 0.5, 0.0, 1.0)
    return rise + top + hump + settle


@pytest.mark.parametrize("top_s", [0.25, 0.29, 0.35])
def test_a_plateaus_top_is_no_first_peak_wherever_it_falls(top_s):
    """Its top moving across the window's end must not switch a 5 % first peak on and off."""
    k = compute_kpis(T, _plateau(top_s, later_hump=0.05), EVENT)
    assert k["shunt_pct"] == 0.0
    assert k["t_shunt_s"] is None
    assert k["overshoot_pct"] > 4.0  # the plateau is still over the final value


def _bump(peak_s: float, height: float = 0.1, width_s: float = 0.08) -> np.ndarray:
    return height * np.exp(-(((np.clip(T - EVENT, 0, None) - peak_s) / width_s) ** 2))


def test_a_peak_the_acceleration_falls_from_is_a_first_peak_even_past_the_window():
    """A peak at 0.25 s whose fall comes after the 0.3 s window, and no later rise above it."""
    k = compute_kpis(T, _plateau(0.25, later_hump=0.0) + _bump(0.25), EVENT)
    assert k["t_shunt_s"] == pytest.approx(0.25, abs=0.02)
    assert k["shunt_pct"] > 5.0


def test_a_tip_ins_peak_after_its_first_peak_window_is_the_hump_and_a_tip_outs_is_not():
    """Matrix v6: 0.3 s after a tip-in the clutch is closing its slip, and the car's excess
    over the rigid car is the hump; a tip-out's shaft may still float in the backlash gap
    until 0.5 s, and its peak there is its first."""
    tau = np.clip(T - EVENT, 0.0, None)
    rigid = 2.0 * (1 - np.exp(-tau / 0.05))
    tip_in = compute_kpis(T, rigid + _bump(0.4, width_s=0.04), EVENT, accel_rigid_m_s2=rigid)
    assert tip_in["shunt_pct"] == 0.0
    assert tip_in["hump_pct"] == pytest.approx(100 * 0.1 / 2.0, rel=0.01)
    down = 2.0 - rigid
    tip_out = compute_kpis(T, down - _bump(0.4, width_s=0.04), EVENT, accel_rigid_m_s2=down)
    assert tip_out["t_shunt_s"] == pytest.approx(0.4, abs=2 * DT)
    assert tip_out["shunt_pct"] == pytest.approx(100 * 0.1 / 2.0, rel=0.01)
    assert tip_out["hump_pct"] == pytest.approx(0.0, abs=0.1)


def test_slip_area_energy_and_relock():
    slip = np.where((T > 0.6) & (T < 1.1), 10.0, 0.0)  # 10 rad/s for 0.5 s
    locked = slip == 0.0
    k = compute_kpis(T, damped_step(), EVENT, slip_rad_s=slip, clutch_loss_w=slip * 50.0,
                     locked=locked)
    assert k["slip_area_rad"] == pytest.approx(5.0, abs=0.02)
    assert k["slip_energy_j"] == pytest.approx(250.0, rel=0.01)
    assert k["relock_s"] == pytest.approx(0.6, abs=2 * DT)


def test_never_relocked_is_null():
    k = compute_kpis(T, damped_step(), EVENT, locked=T < 1.0)
    assert k["relock_s"] is None


def test_bad_arrays_are_rejected():
    with pytest.raises(ValueError, match="equal"):
        compute_kpis(T, T[:-1], EVENT)


def _with_trend(a: np.ndarray, slope: float) -> np.ndarray:
    """``a`` on a falling quasi-static line after the event (aero drag as the car speeds up)."""
    return a + slope * np.clip(T - EVENT, 0.0, None)


def test_a_hump_after_the_first_peak_window_is_its_own_kpi_against_the_trend():
    base = _with_trend(2.0 * (1 - np.exp(-np.clip(T - EVENT, 0, None) / 0.05)), -0.1)
    hump = base + 0.1 * np.exp(-(((T - EVENT - 0.9) / 0.1) ** 2))  # +5 % of the step at 0.9 s
    k0, k1 = compute_kpis(T, base, EVENT), compute_kpis(T, hump, EVENT)
    assert k0["hump_pct"] == pytest.approx(0.0, abs=0.3)  # the trend alone is no hump
    assert k1["hump_pct"] == pytest.approx(5.0 * 2.0 / (k1["a_final_m_s2"] - k1["a_initial_m_s2"]),
                                           abs=0.3)
    assert k1["shunt_pct"] == pytest.approx(k0["shunt_pct"], abs=0.1)  # not a first peak


def _closing(relock_after_event_s: float) -> tuple[np.ndarray, np.ndarray]:
    """A car that slips until ``relock_after_event_s`` and humps up to +0.15 m/s^2 (7.5 % of
    a 2 m/s^2 step) while the clutch closes, from 0.6 s to the relock (a half sine), on a
    gently falling trend; and its locked series."""
    tau = T - EVENT
    a = _with_trend(2.0 * (1 - np.exp(-np.clip(tau, 0, None) / 0.05)), -0.01)
    closing = (tau > 0.6) & (tau < relock_after_event_s)
    a = a + np.where(closing, 0.15 * np.sin(np.pi * (tau - 0.6) / (relock_after_event_s - 0.6)),
                     0.0)
    return a, ~((tau > 0.0) & (tau < relock_after_event_s))


def test_the_hump_is_measured_against_the_locked_tail_not_the_closing():
    """The second half of a 2.5 s run starts before a relock at 1.4 s: a line fitted there
    takes the hump's end as the trend and reads it low; the locked tail's line does not."""
    a, locked = _closing(1.4)
    slip = np.where(locked, 0.0, 1.0)
    honest = compute_kpis(T, a, EVENT, slip_rad_s=slip, locked=locked)
    lenient = compute_kpis(T, a, EVENT)  # no clutch state: the second half's line
    step = honest["a_final_m_s2"] - honest["a_initial_m_s2"]
    assert honest["relock_s"] == pytest.approx(1.4, abs=2 * DT)
    assert honest["hump_pct"] == pytest.approx(100 * 0.15 / step, abs=0.4)
    assert lenient["hump_pct"] < honest["hump_pct"] - 1.0


def test_a_late_relock_leaves_no_tail_to_fit_and_the_hump_is_taken_against_a_final():
    """Relocked 2.2 s after the event: 0.3 s of locked tail, under the 0.5 s a trend needs;
    the run's final value is the reference (without the rigid car's acceleration)."""
    a, locked = _closing(2.2)
    k = compute_kpis(T, a, EVENT, slip_rad_s=np.where(locked, 0.0, 1.0), locked=locked)
    after_first_peak = T - EVENT > TIP_IN_WINDOW_S
    expected = 100 * float(np.max(a[after_first_peak] - k["a_final_m_s2"])) / (
        k["a_final_m_s2"] - k["a_initial_m_s2"])
    assert k["hump_pct"] == pytest.approx(expected, rel=1e-9)


def test_with_the_rigid_cars_acceleration_the_hump_is_read_against_it_whatever_the_tail():
    """Matrix v4: the plant records the rigid car's acceleration (plant/quasi_static.py); the
    hump is the car's excess over it, a late relock or none at all, and the lock-up's shuffle
    in the tail moves it not at all."""
    tau = T - EVENT
    rigid = _with_trend(2.0 * (1 - np.exp(-np.clip(tau, 0, None) / 0.05)), -0.01)
    for relock in (1.4, 2.2, 3.0):  # 3.0: past the run's end, never relocked
        a, locked = _closing(relock)
        shuffle = np.where(locked & (tau > relock), 0.1 * np.sin(2 * math.pi * 2.5 * tau), 0.0)
        k = compute_kpis(T, a + shuffle, EVENT, slip_rad_s=np.where(locked, 0.0, 1.0),
                         locked=locked, accel_rigid_m_s2=rigid)
        step = k["a_final_m_s2"] - k["a_initial_m_s2"]
        closing = (tau > TIP_IN_WINDOW_S) & ~locked
        expected = 100 * float(np.max((a - rigid)[closing])) / step
        assert k["hump_pct"] == pytest.approx(max(expected, 100 * 0.1 / step), rel=1e-9)
    flat = compute_kpis(T, rigid, EVENT, accel_rigid_m_s2=rigid)
    assert flat["hump_pct"] == 0.0


def test_residual_shuffle_is_half_the_swing_about_the_trend_after_one_second():
    a = _with_trend(np.where(T > EVENT, 2.0, 0.0), -0.1) + np.where(
        T > EVENT + 1.0, 0.04 * np.sin(2 * math.pi * 2.5 * T), 0.0)
    k = compute_kpis(T, a, EVENT)
    step = k["a_final_m_s2"] - k["a_initial_m_s2"]
    # (the line fitted over 3.75 cycles tilts a little with the sine: ~10 %)
    assert k["residual_shuffle_pct"] == pytest.approx(100 * 0.04 / step, rel=0.15)
    assert compute_kpis(T, _with_trend(np.where(T > EVENT, 2.0, 0.0), -0.1),
                        EVENT)["residual_shuffle_pct"] == pytest.approx(0.0, abs=1e-6)


def test_overshoot_against_the_quasi_static_value_does_not_count_the_drag_gained_since():
    a = _with_trend(damped_step(0.3, 2.5), -0.2)
    k = compute_kpis(T, a, EVENT)
    assert k["overshoot_qs_pct"] < k["overshoot_pct"]
    expected = 100 * math.exp(-math.pi * 0.3 / math.sqrt(1 - 0.09))
    assert k["overshoot_qs_pct"] == pytest.approx(expected, abs=1.5)
