"""Relock is bounded for every calibration the calibration module accepts: whatever the gains
(down to 0, where the slip never closes by itself), the re-engagement ramps to full clamp
after ``reengage_timeout_steps`` and leaves only once the clutch is locked. Checked on the
in-process loop (the real plant, the integer core) over calibrations drawn inside
:data:`ecu.calibration.LIMITS`; and every value outside them is refused by name."""

import pytest
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

from ecu.calibration import LIMITS, CalibrationError, calibrate
from ecu.modes import IDLE, REENGAGE
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

PARAMS = default_params()
VEHICLE = vehicle_data(PARAMS)
BASES = {law: calibrate(VEHICLE, law=law) for law in ("paper", "feedforward")}
PERIOD_S = 0.010


def full_clamp_closing_steps(torque_nm: float) -> int:
    """The longest a full clamp takes to close a slip: the engine at its rev limit against a
    transmission at rest, decelerated by the slipping capacity less the engine torque."""
    p = PARAMS
    capacity_nm = p.mu_slip * p.clutch_radius_m * p.clamp_force_max_n
    seconds = p.flywheel_inertia_kg_m2 * p.engine_rev_limit_rad_s / (capacity_nm - torque_nm)
    return int(seconds / PERIOD_S) + 1

gains = st.integers(0, LIMITS["gain_tip_in"][1])
calibrations = st.builds(
    lambda law, k, k0, schedule, du, rate, kp, control, confirm: BASES[law].with_changes(
        gain_tip_in=k, gain_backlash=k, gain_tip_out=k, sched_nobl_k0=k0, sched_bl_k0=k0,
        schedule=schedule if law == "paper" else 0, reengage_du_max=du, reengage_du_min=du,
        reengage_du_rate=rate, slip_kp_unm=kp, control_steps=control,
        lock_confirm_steps=confirm),
    law=st.sampled_from(sorted(BASES)),
    k=st.one_of(st.integers(0, 30), gains), k0=st.one_of(st.integers(0, 30), gains),
    schedule=st.integers(0, 1), du=st.integers(0, 2000), rate=st.integers(1, 50),
    kp=st.integers(0, 100_000), control=st.integers(1, 100), confirm=st.integers(1, 10))


@seed(20261216)
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          phases=[Phase.explicit, Phase.reuse, Phase.generate])  # a shrink runs for minutes
@given(cal=calibrations, gear=st.integers(1, 3), scenario=st.sampled_from(
    ["tip-in", "tip-in-backlash", "tip-out"]))
def test_every_accepted_calibration_relocks_within_the_timeout_and_the_ramp(cal, gear,
                                                                           scenario):
    sc = load_scenario(scenario)
    bound = (cal.reengage_timeout_steps + -(-cal.clamp_max_raw // cal.clamp_ramp_raw)
             + full_clamp_closing_steps(max(sc.torque_from_nm, sc.torque_to_nm))
             + cal.lock_confirm_steps)
    bound_s = (cal.control_steps + bound) * PERIOD_S
    log: list = []
    trace = run(sc.with_overrides(gear=gear, duration_s=sc.event_s + bound_s + 1.5), cal,
                ecu_log=log)
    modes = [o.mode for _, o in log]
    reengaging = [i for i, m in enumerate(modes) if m == REENGAGE]
    assert reengaging, "the event was handled"
    # out of REENGAGE in time, into IDLE, and the clutch locked at the end (the plant's
    # locked clutch is one body: its slip is exactly 0)
    assert reengaging[-1] - reengaging[0] + 1 <= bound
    assert modes[-1] == IDLE
    assert trace["slip_rad_s"][-1] == 0.0


def test_a_calibration_that_cannot_close_the_slip_relocks_at_the_timeout():
    """K = 0 in the paper's law: no clutch torque at all through the event; the timeout's
    ramp to full clamp locks it."""
    cal = BASES["paper"].with_changes(schedule=0, gain_tip_in=0, gain_backlash=0,
                                      gain_tip_out=0)
    log: list = []
    sc = load_scenario("tip-in")
    trace = run(sc.with_overrides(duration_s=sc.event_s + 7.0), cal, ecu_log=log)
    reengaging = [i for i, (_, o) in enumerate(log) if o.mode == REENGAGE]
    assert len(reengaging) > cal.reengage_timeout_steps  # it did wait for the timeout
    assert log[-1][1].mode == IDLE and trace["locked"][-1] == 1.0  # at full clamp


@pytest.mark.parametrize("field, value", [
    ("gain_tip_in", 20_001), ("gain_max", 65_535), ("clamp_ramp_raw", 0), ("law", 2),
    ("reengage_timeout_steps", 0), ("ff_start_q8", 257), ("control_steps", 0),
])
def test_a_value_outside_its_limits_is_refused_by_name(field, value):
    lo, hi, why = LIMITS[field]
    with pytest.raises(CalibrationError,
                       match=rf"calibration {field} = {value}: expected {lo} to {hi}"):
        BASES["paper"].with_changes(**{field: value})


def test_a_torque_following_idle_clamp_needs_its_margin_and_offset():
    ff = BASES["feedforward"]
    for margin, offset in ((200, 24_000_000), (305, 1_999_999), (2000, 24_000_000)):
        with pytest.raises(CalibrationError, match="idle_margin_q8"):
            ff.with_changes(idle_margin_q8=margin, idle_offset_unm=offset)
    assert ff.with_changes(idle_margin_q8=256, idle_offset_unm=2_000_000).idle_margin_q8 == 256
