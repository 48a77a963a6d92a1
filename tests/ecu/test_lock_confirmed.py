"""The ramp to the idle clamp waits for the slip to be gone (``lock_exact_raw``,
``lock_settle_steps``, :func:`ecu.controller.lock_confirmed`), not only inside the 5 rpm lock
band: the ramp adds 0.5 N m of capacity a millisecond, so starting it with 0.3 rad/s of slip
left closed the rest at once and the flywheel's momentum reached the wheels as a jolt at
lock-up. The band alone stays the paper law's rule (no settling calibrated)."""

from __future__ import annotations

import pytest

from ecu.calibration import calibrate
from ecu.controller import lock_confirmed
from ecu.modes import REENGAGE
from ecu.reference_phase import lock_confirmed as float_confirmed
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
BAND_ONLY = FF.with_changes(lock_settle_steps=0)
T50_G3 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=3, torque_to_nm=50.0)


def test_the_feedforward_law_waits_for_the_slip_and_the_paper_law_for_the_band():
    paper = calibrate(vehicle_data(default_params()))
    assert paper.lock_settle_steps == 0
    assert 0 < FF.lock_exact_raw < FF.lock_slip_raw and FF.lock_settle_steps > FF.lock_confirm_steps


@pytest.mark.parametrize("cal", [FF, BAND_ONLY])
def test_locked_means_in_the_band_long_enough_and_near_zero_or_settled(cal):
    confirm, exact, settle = cal.lock_confirm_steps, cal.lock_exact_raw, cal.lock_settle_steps
    in_band = cal.lock_slip_raw
    assert not lock_confirmed(confirm - 1, 0, cal)
    assert lock_confirmed(confirm, exact, cal) and lock_confirmed(confirm, -exact, cal)
    assert lock_confirmed(confirm, in_band, cal) == (settle == 0)
    assert lock_confirmed(max(confirm, settle), in_band, cal)
    for count in range(0, 40):
        for slip in (-in_band, -exact - 1, 0, exact + 1, in_band):
            assert float_confirmed(cal, count, slip) == lock_confirmed(count, slip, cal)


def _ramp_start_slip_raw(cal) -> int:
    """The slip's magnitude (0.25 rpm) the ECU read in the period it began ramping the clamp
    of a closing back up (the request rising by the ramp's step)."""
    log: list = []
    run(T50_G3, cal, ecu_log=log)
    for (x, out), (_, after) in zip(log, log[1:], strict=False):
        if out.mode == REENGAGE and after.clamp_force_req_raw - out.clamp_force_req_raw \
                >= cal.clamp_ramp_raw // 2:
            return abs(x.engine_speed_raw - x.trans_speed_raw)
    raise AssertionError("the clamp never ramped back")


def test_the_ramp_starts_once_the_slip_is_gone_not_while_it_still_closes():
    """Measured on T50 in 3rd gear: at 1 LSB; the band alone starts it at 14 LSB (0.37 rad/s)."""
    assert _ramp_start_slip_raw(FF) <= FF.lock_exact_raw + 1  # the next period's reading
    assert _ramp_start_slip_raw(BAND_ONLY) > 4 * FF.lock_exact_raw


def test_waiting_for_the_slip_takes_the_jolt_out_of_the_lock_up():
    """Measured: hump 3.66 % against 5.35 % with the band alone, relock 1.34 s against 1.30 s,
    lock-up jerk 0.33 against 0.70 m/s^3. The first peak against the quasi-static
    acceleration is 2.1 %: against the final value (5.0 %) it is the top of a plateau the car
    falls from with its speed's drag (docs/robust: a nominal miss of matrix v5)."""
    waited, banded = (trace_kpis(run(T50_G3, cal)) for cal in (FF, BAND_ONLY))
    assert waited["hump_pct"] < banded["hump_pct"] - 0.7
    assert waited["relock_s"] <= 1.5 and waited["overshoot_qs_pct"] <= 3.0
    assert waited["lockup_jerk_m_s3"] < banded["lockup_jerk_m_s3"]


@pytest.mark.parametrize("slow_plan", [False, True])
def test_a_closing_that_stalls_at_the_bands_edge_past_its_plan_is_finished(slow_plan):
    """A heavy car on a weak clutch behind a 46 ms actuator and 10 ms of delay (a Monte Carlo
    draw, exactly: the hover is sensitive to it): its slip hovers at 0.45-0.7 rad/s, in and out
    of the 5 rpm band, after the plan's end. Waiting for it to settle relocked at 2.89 s; past
    the plan the band will do: 1.66 s on the 1.5 s plan. That actuator is slow (its lag and
    delay over 40 ms), so the shipped plan runs to 2.4 s (``close_plan_slow_steps``): 2.42 s.
    With the friction learnt in fewer periods (``friction_rate_q8``) the slip is 2.7 rad/s
    at the 1.5 s plan's end and relocks at 1.80 s; the bound is the 2.89 s it is not."""
    cal = FF if slow_plan else FF.with_changes(close_slow_excess_q12=0)
    heavy = load_scenario("tip-in").with_overrides(grade_rad=-0.04037472867055787)
    kpis = trace_kpis(run(heavy, cal, actuator_tau_s=0.04603932633365737, input_delay_s=0.01,
                          mass_kg=1787.9569113739271, mu_scale=0.9620828249752645,
                          tyre_stiffness_scale=0.9105380042781915))  # hil montecarlo's run 5003
    plan_end_s = (cal.close_plan_slow_steps if slow_plan else cal.close_plan_steps) \
        * cal.task_period_us * 1e-6
    assert kpis["relock_s"] is not None and kpis["relock_s"] < plan_end_s + 0.35
    assert kpis["relock_s"] > plan_end_s - 0.1  # the plan it ran is the one meant
