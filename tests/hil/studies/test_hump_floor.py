"""The hump floor: the least hump a closing of a case's slip could give within the relock
target. Its arithmetic on a trace whose answer is known, and on the real car: a
run that relocked in time humped at least its floor."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from hil.params import build_calibration
from hil.studies import robust
from hil.studies.hump_floor import budget, car_side_kg_m2, floor_rows

DT = 0.001


class _Trace(dict):
    scenario = SimpleNamespace(event_s=0.5)


def _trace(slip_peak_rad_s: float, t_peak_s: float, step_nm: float) -> _Trace:
    t = np.arange(0.0, 3.0, DT)
    tau = t - 0.5
    slip = np.where((tau > 0) & (tau < 1.4), slip_peak_rad_s * np.exp(
        -(((tau - t_peak_s) / 0.2) ** 2)), 0.0)
    torque = np.where(tau > 0.05, 10.0 + step_nm, 10.0)
    return _Trace(t_s=t, slip_rad_s=slip, clutch_torque_nm=torque)


def test_the_floor_spends_the_momentum_from_the_slips_peak_by_the_relock_target():
    """20 rad/s at 0.25 s behind a 0.17 kg m^2 flywheel: 3.4 N m s, spent over the 1.25 s
    to the 1.5 s relock as 2.72 N m, 4.53 % of a 60 N m step."""
    b = budget(_trace(20.0, 0.25, 60.0), flywheel_kg_m2=0.17)
    assert b["step_nm"] == pytest.approx(60.0)
    assert b["t_max_s"] == pytest.approx(0.25, abs=DT)
    assert b["need_nm_s"] == pytest.approx(3.4, rel=1e-3)
    assert b["floor_pct"] == pytest.approx(100 * 3.4 / (60 * 1.25), rel=2e-3)
    # the budget: 5 % of the step from the peak to 1.5 s
    assert b["ratio"] == pytest.approx(3.4 / (60 * 0.05 * 1.25), rel=2e-3)


def test_the_cars_side_takes_its_share_of_the_closing():
    """The excess also speeds up the car's side: the slip closes at E / J, J = If Jc /
    (If + Jc). 1st gear's Jc is (2 x 1 + 1400 x 0.32^2) / 12.98^2 = 0.863 kg m^2."""
    vehicle = build_calibration({}).vehicle
    jc = car_side_kg_m2(vehicle, 1)
    assert jc == pytest.approx((2.0 + 1400 * 0.32**2) / 12.98**2, rel=1e-3)
    assert car_side_kg_m2(vehicle, 3) > car_side_kg_m2(vehicle, 2) > jc
    alone, shared = (budget(_trace(20.0, 0.25, 60.0), 0.17, side) for side in (math.inf, jc))
    assert shared["need_nm_s"] == pytest.approx(alone["need_nm_s"] * jc / (0.17 + jc))
    assert shared["floor_pct"] < alone["floor_pct"]


def test_a_slip_that_peaks_late_has_less_time_to_close():
    early, late = (budget(_trace(20.0, t, 60.0), 0.17) for t in (0.25, 0.8))
    assert late["floor_pct"] > early["floor_pct"]


def test_a_tip_in_that_relocked_in_time_humped_at_least_its_floor():
    cal = build_calibration({})
    selected = robust.cases(["S1", "S2", "T50", "S3"], [1, 3], ["nominal", "gross"])
    rows = floor_rows(selected, cal)
    assert {r["case"] for r in rows} == {"S1/g1/nominal", "S1/g3/nominal", "S2/g1/nominal",
                                          "S2/g3/nominal", "T50/g1/nominal",
                                          "T50/g3/nominal"}  # nominal tip-ins only
    in_time = [r for r in rows if r["relock_s"] is not None and r["relock_s"] <= 1.5]
    assert len(in_time) >= 3
    for r in in_time:
        assert r["hump_pct"] >= r["floor_pct"], r
    for r in rows:  # ... and every run at least the floor by its own relock
        assert r["hump_pct"] >= r["floor_at_relock_pct"], r
