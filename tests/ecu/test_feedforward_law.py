"""The feed-forward law (``law="feedforward"``): an idle clamp just above what the locked
clutch carries, a clutch torque that gives the desired acceleration with an I-correction that
waits for the ramp, gains scaled per gear; checked through whole events on the in-process loop
(the real plant, the integer core) and on the controller's pure functions."""


import pytest

from ecu.calibration import (
    IDLE_LARGER,
    IDLE_SUM,
    LAW_FEEDFORWARD,
    LAW_PAPER,
    CalibrationError,
    calibrate,
)
from ecu.controller import (
    corrected_torque,
    feedforward_torque,
    gain,
    idle_clamp,
    locked_torque,
)
from ecu.core import initial_state, step
from ecu.modes import IDLE, REENGAGE, TIP_IN
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

VEHICLE = vehicle_data(default_params())
FF = calibrate(VEHICLE, law="feedforward")
PAPER = calibrate(VEHICLE)


def outputs(scenario: str, cal, gear: int = 1):
    log = []
    run(load_scenario(scenario).with_overrides(gear=gear), cal, ecu_log=log)
    return [o for _, o in log]


def test_the_law_is_a_choice_of_the_calibration_and_the_paper_law_is_unchanged():
    assert (FF.law, PAPER.law) == (LAW_FEEDFORWARD, LAW_PAPER)
    assert PAPER.idle_margin_q8 == 0 and all(g.gain_scale_q8 == 256 for g in PAPER.gears)
    assert [g.gain_scale_q8 for g in FF.gears] == [256, 434, 644]  # n1/n: 12.98/7.65, /5.16
    assert [g.slip_scale_q8 for g in FF.gears] == [256, 151, 102]  # n/n1: closing undoes it
    for g in FF.gears:  # the slip closes with the same torque per rad/s in every gear
        assert g.gain_scale_q8 * g.slip_scale_q8 == pytest.approx(65536, rel=0.01)
    with pytest.raises(CalibrationError, match="law 'fast': expected paper or feedforward"):
        calibrate(VEHICLE, law="fast")


def _clamp_nm(capacity_nm: float) -> int:
    return int(round(capacity_nm / (0.30 * VEHICLE.clutch_radius_m) / 0.1))


def test_at_idle_the_clamp_follows_the_carried_torque_with_its_margin_and_its_offset():
    """The larger of margin x carried + 2 N m and carried + offset (IDLE_LARGER, shipped):
    the margin covers the friction's spread, the offset the torque's rise before an event
    starts, and a clutch needs both, not their sum (IDLE_SUM: 1.28x the engine torque's
    capacity at S3's 90 N m)."""
    g1 = FF.gear(1)
    assert FF.idle_form == IDLE_LARGER
    cal = FF.with_changes(idle_margin_q8=320, idle_offset_unm=10_000_000)  # 1.25x, 10 N m
    assert abs(idle_clamp(5000, 0, g1, cal) - _clamp_nm(50 * 1.25 + 2)) <= 1  # the margin
    assert abs(idle_clamp(2000, 0, g1, cal) - _clamp_nm(20 + 10)) <= 1  # the offset
    summed = cal.with_changes(idle_form=IDLE_SUM)
    assert abs(idle_clamp(5000, 0, g1, summed) - _clamp_nm(50 * 1.25 + 10)) <= 1
    assert abs(idle_clamp(5000, 0, g1, FF) - _clamp_nm(max(
        50 * FF.idle_margin_q8 / 256 + 2, 50 + FF.idle_offset_unm * 1e-6))) <= 1
    assert idle_clamp(-5000, 0, g1, FF) == idle_clamp(5000, 0, g1, FF)  # coasting: |torque|
    assert idle_clamp(5000, 0, g1, PAPER) == PAPER.clamp_max_raw  # the paper: full clamp
    assert idle_clamp(5000, 0, None, FF) == FF.clamp_max_raw  # no gear: full clamp
    # the flywheel's torque counts: braking at 10 rad/s^2 of the wheels adds If*n*10
    assert idle_clamp(0, -10_000, g1, FF) > idle_clamp(0, 0, g1, FF)


def test_the_feedforward_is_the_locked_torque_at_the_desired_acceleration_plus_ic_over_n_du():
    g1 = FF.gear(1)
    assert feedforward_torque(9000, 6000, 0, g1) == locked_torque(9000, 6000, g1)
    extra = feedforward_torque(9000, 6000, 200, g1) - feedforward_torque(9000, 6000, 0, g1)
    ic_over_n = VEHICLE.vehicle_inertia_kg_m2 / VEHICLE.gear_ratios[1]  # N m per rad/s^2
    assert extra == pytest.approx(ic_over_n * 0.2 * 1e6, rel=1e-3)
    assert corrected_torque(50_000_000, -100, 500, FF) == 50_000_000 - 50_000  # either sign
    assert corrected_torque(10, -100, 500, FF) == 0  # never below 0


def test_the_gain_scales_with_the_gear():
    k1 = gain(TIP_IN, 0, FF, FF.gear(1).gain_scale_q8)
    k3 = gain(TIP_IN, 0, FF, FF.gear(3).gain_scale_q8)
    assert k3 == round(k1 * 644 / 256)


@pytest.mark.parametrize("scenario", ["tip-in", "tip-in-backlash", "tip-out"])
@pytest.mark.parametrize("gear", [1, 3])
def test_a_whole_event_ends_idle_at_the_idle_clamp_not_at_full_clamp(scenario, gear):
    outs = outputs(scenario, FF, gear)
    seq = [o.mode for i, o in enumerate(outs) if i == 0 or outs[i - 1].mode != o.mode]
    assert seq[0] == IDLE and seq[-1] == IDLE and REENGAGE in seq
    idle = [o for o in outs if o.mode == IDLE]
    assert max(o.clamp_force_req_raw for o in idle) < FF.clamp_max_raw  # never full
    assert all(o.intervention == 0 for o in idle)


def test_the_correction_waits_for_the_ramp_and_the_window():
    """While the feed-forward ramps (and one 40 ms window after), the clutch torque is the
    feed-forward alone: the I-law would wind up on the window's lag."""
    cal = FF.with_changes(ff_ramp_q16=65536 // 10)  # a 10-step ramp
    log = []
    run(load_scenario("tip-in"), cal, ecu_log=log)
    st = initial_state(cal)
    for _ in range(64):  # the loop's pre-roll
        st, _o = step(st, log[0][0], cal)
    integ = []
    for x, _o in log:
        st, out = step(st, x, cal)
        integ.append((out.mode, st.event_steps, st.integ))
    during = [i for mode, k, i in integ if mode == TIP_IN and k <= 10 + cal.accel_window_steps]
    after = [i for mode, k, i in integ if mode == TIP_IN and k > 10 + cal.accel_window_steps]
    assert during and all(i == 0 for i in during)
    assert any(i != 0 for i in after)
