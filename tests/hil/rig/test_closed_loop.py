"""Closed loop in one process (MIL): what the ECU must achieve on the paper's scenarios, with the
thresholds written down (issue 4). Each run is a 5 s scenario at the 1 ms plant step."""

from functools import cache

import pytest

from ecu.calibration import calibrate
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

VEHICLE = vehicle_data(default_params())
RELOCK_BOUND_S = 3.5  # every scenario is locked again at full clamp within this


@cache
def kpis(name: str, control: str | None, period_s: float = 0.010, **over):
    cal = None if control is None else calibrate(VEHICLE, period_s, schedule=control,
                                                 gain_form=over.pop("gain_form", "after"))
    return trace_kpis(run(load_scenario(name), cal, **over))


class TestTipIn:
    def test_k250_cuts_overshoot_by_80_percent_and_settles_twice_as_fast(self):
        open_, ctrl = kpis("tip-in", None), kpis("tip-in", "constant")
        assert ctrl["overshoot_pct"] <= 0.2 * open_["overshoot_pct"]
        assert ctrl["settling_s"] <= 0.5 * open_["settling_s"]

    def test_gain_program_cuts_slip_area_clearly_and_keeps_overshoot_small(self):
        const, prog = kpis("tip-in", "constant"), kpis("tip-in", "paper")
        assert prog["slip_area_rad"] <= 0.6 * const["slip_area_rad"]
        assert prog["overshoot_pct"] <= 0.25 * kpis("tip-in", None)["overshoot_pct"]

    def test_gain_after_the_integrator_is_the_form_that_cuts_slip(self):
        after = kpis("tip-in", "paper")
        inside = kpis("tip-in", "paper", gain_form="inside")
        assert after["slip_area_rad"] <= 0.7 * inside["slip_area_rad"]


class TestBacklashAndTipOut:
    def test_s2_k150_removes_the_oscillation(self):
        open_, ctrl = kpis("tip-in-backlash", None), kpis("tip-in-backlash", "constant")
        assert ctrl["overshoot_pct"] <= 0.2 * open_["overshoot_pct"]
        assert ctrl["settling_s"] <= 0.5 * open_["settling_s"]

    def test_s3_k20_removes_the_oscillation(self):
        open_, ctrl = kpis("tip-out", None), kpis("tip-out", "constant")
        assert ctrl["overshoot_pct"] <= 0.4 * open_["overshoot_pct"]
        assert ctrl["settling_s"] <= 0.5 * open_["settling_s"]


@pytest.mark.parametrize("name", ["tip-in", "tip-in-backlash", "tip-out"])
@pytest.mark.parametrize("control", ["constant", "paper"])
def test_relocks_at_full_clamp_in_bounded_time_without_a_lockup_jerk(name, control):
    k = kpis(name, control)
    assert k["relock_s"] is not None and k["relock_s"] <= RELOCK_BOUND_S
    assert k["lockup_jerk_m_s3"] < kpis("tip-in", None)["peak_jerk_m_s3"]


@pytest.mark.parametrize("name", ["tip-in", "tip-in-backlash", "tip-out"])
def test_5_ms_and_10_ms_task_periods_agree(name):
    k10, k5 = kpis(name, "constant", 0.010), kpis(name, "constant", 0.005)
    assert k5["overshoot_pct"] == pytest.approx(k10["overshoot_pct"], abs=5.0)
    assert k5["slip_area_rad"] == pytest.approx(k10["slip_area_rad"], rel=0.15)
    assert k5["relock_s"] == pytest.approx(k10["relock_s"], abs=0.5)


@pytest.mark.parametrize("name", ["tip-in", "tip-in-backlash", "tip-out"])
def test_the_ecu_picks_the_scenarios_mode(name):
    log = []
    run(load_scenario(name), calibrate(VEHICLE, 0.010), ecu_log=log)
    modes = {out.mode for _, out in log}
    expected = {"tip_in": 2, "tip_in_backlash": 3, "tip_out": 4}[
        load_scenario(name).control["expected_mode"]]
    assert expected in modes and not ({2, 3, 4} - {expected}) & modes


