"""The clamp-force servo and its gate: the request adds K x the measured force's error, but
only through an event, on a valid following actuator, and once the ECU has seen that the
actuator is slow (it moves less than the gate's fraction of its error per period); a fast
actuator behind a delay, where the servo rings, never gets it."""

from dataclasses import replace

from ecu.calibration import SERVO_MIN_LAG_S, calibrate
from ecu.controller import RESPONSE_SUM_MAX, actuator_response, servo_command, servo_engaged
from ecu.core import initial_state, step
from ecu.modes import IDLE, TIP_IN
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
S1 = load_scenario("tip-in").with_overrides(duration_s=2.0)


def test_the_shipped_law_has_the_servo_gated_to_actuators_slower_than_its_bound():
    assert FF.actuator_kf_q8 == 384  # K = 1.5
    assert FF.servo_gate_q8 == round(256 * 0.010 / SERVO_MIN_LAG_S)  # T / 50 ms at 10 ms
    assert calibrate(vehicle_data(default_params())).actuator_kf_q8 == 0  # the paper's: none


def test_the_servo_adds_its_gain_times_the_measured_force_error_within_the_clamp_range():
    cal = FF.with_changes(actuator_kf_q8=192)  # 0.75
    assert servo_command(10_000, 6_000, cal) == 13_000  # 4000 short: 0.75 x 4000 more
    assert servo_command(6_000, 10_000, cal) == 3_000  # and less when the force is ahead
    assert servo_command(39_000, 20_000, cal) == cal.clamp_max_raw  # never beyond full
    assert servo_command(1_000, 30_000, cal) == 0
    assert servo_command(10_000, 6_000, cal.with_changes(actuator_kf_q8=0)) == 10_000
    # a request and a force of 0 are errors from 0, not from 1 (0.1 N)
    assert servo_command(0, 0, FF) == 0
    assert servo_command(100, 0, FF) == 100 + round(100 * FF.actuator_kf_q8 / 256)


def test_the_response_sums_add_the_move_and_the_error_that_drove_it():
    # last period: measured 5000, 8000 requested; now 5600: moved 600 of an error of 3000
    assert actuator_response(5_000, 8_000, 5_600, 10, 20) == (610, 3_020)
    assert actuator_response(5_000, 2_000, 4_400, 0, 0) == (600, 3_000)  # either direction
    assert actuator_response(-1, 8_000, 5_600, 10, 20) == (10, 20)  # nothing seen: no sample
    assert actuator_response(5_000, 8_000, 70_000, 0, 0) == (60_535, 3_000)  # raw clamped


def test_the_response_sums_halve_together_so_they_keep_their_ratio_and_stay_bounded():
    moved, lag = actuator_response(0, 40_000, 4_000, RESPONSE_SUM_MAX // 10, RESPONSE_SUM_MAX)
    assert (moved, lag) == ((RESPONSE_SUM_MAX // 10 + 4_000) >> 1,
                            (RESPONSE_SUM_MAX + 40_000) >> 1)
    moved, lag = RESPONSE_SUM_MAX, 0  # a force that moves with no request to follow
    moved, lag = actuator_response(0, 0, 65_535, moved, lag)
    assert moved <= RESPONSE_SUM_MAX


def test_the_gate_wants_evidence_and_a_slow_response():
    cal = FF  # gate 51/256 = 0.2 of the error per period, evidence 1000 (100 N)
    assert servo_engaged(1_000, 6_000, cal)  # 1/6 of its error per period: slow
    assert not servo_engaged(999, 100_000, cal)  # too little seen yet
    assert not servo_engaged(1_000, 5_000, cal)  # 1/5 of 256 is 51.2 > 51: not slow
    assert not servo_engaged(1_000, 1_500, cal)  # 2/3: a fast actuator behind a delay
    assert not servo_engaged(1_000, 6_000, cal.with_changes(actuator_kf_q8=0))  # no servo


def _to_the_event(cal, tau_s: float):
    log = []
    run(S1, cal, ecu_log=log, actuator_tau_s=tau_s)
    st = initial_state(cal)
    for xi, _o in log:
        st, out = step(st, xi, cal)
        if out.mode == TIP_IN:
            return st, xi, log
    raise AssertionError("no tip-in")


def test_the_servo_acts_only_through_an_event_on_a_valid_following_slow_actuator():
    st, x, log = _to_the_event(FF, 0.1)
    slow = st._replace(clamp_moved_raw=10_000, clamp_lag_raw=100_000)  # 0.1 per period
    far = replace(x, clamp_actual_raw=max(0, st.clamp_raw - 3000))
    new, out = step(slow, far, FF)
    assert out.clamp_force_req_raw > new.clamp_raw
    new, out = step(slow._replace(clamp_lag_raw=20_000), far, FF)  # 0.5 per period: fast
    assert out.clamp_force_req_raw == new.clamp_raw
    for bad in (replace(far, actuator_ok=False), replace(far, actuator_status_raw=1)):
        new, out = step(slow, bad, FF)
        assert out.clamp_force_req_raw == new.clamp_raw  # open loop: the target itself
        assert new.clamp_seen_raw == -1  # and nothing learnt from it
    new, out = step(slow, replace(far, engine_ok=False), FF)  # a fault: its own ramp only
    assert out.mode == 6 and out.clamp_force_req_raw == new.clamp_raw
    idle = initial_state(FF)._replace(clamp_moved_raw=10_000, clamp_lag_raw=100_000)
    for xi, _o in log[:40]:  # at idle, before the event: open loop, nothing learnt
        idle, out = step(idle, replace(xi, clamp_actual_raw=0), FF)
    assert out.mode == IDLE and out.clamp_force_req_raw == idle.clamp_raw
    assert (idle.clamp_moved_raw, idle.clamp_lag_raw) == (10_000, 100_000)


def _servo_steps(cal, **model):
    """Periods of S1's event where the request differs from the ECU's target (replayed
    through the core: the log starts after the pre-roll, so idle steps may differ), and the
    KPIs."""
    log = []
    trace = run(S1, cal, ecu_log=log, **model)
    st, engaged = initial_state(cal), 0
    for xi, out in log:
        st, _ = step(st, xi, cal)
        engaged += out.mode != IDLE and out.clamp_force_req_raw != st.clamp_raw
    return engaged, trace_kpis(trace)


def test_a_slow_actuator_gets_the_servo_and_follows_faster():
    """S1 with a 0.1 s actuator: the gate opens within the event and the overshoot falls
    well below what the open-loop request gives (0.75 against 1.71 % measured, with the
    micro-slip push limited; 0.75 against 3.6 % before that limit)."""
    engaged, servo = _servo_steps(FF, actuator_tau_s=0.1)
    _, open_loop = _servo_steps(FF.with_changes(actuator_kf_q8=0), actuator_tau_s=0.1)
    assert engaged > 10
    assert servo["overshoot_pct"] < 0.6 * open_loop["overshoot_pct"]


def test_a_fast_actuator_behind_a_delay_never_gets_the_servo():
    """A 2 ms actuator seen through 10 ms of delay (where the ungated servo overshoots
    ~40 %): the request stays the target throughout, as with no servo at all."""
    model = {"actuator_tau_s": 0.002, "input_delay_s": 0.010}
    engaged, gated = _servo_steps(FF, **model)
    _, ungated = _servo_steps(FF.with_changes(servo_gate_q8=256), **model)
    assert engaged == 0
    assert ungated["overshoot_pct"] > gated["overshoot_pct"] + 10.0
