"""The ECU step, cycle by cycle: exact integers after each step, mode transitions for pedal
traces, faults. This is how a user tests a change to the core."""

from dataclasses import replace

from ecu.core import EcuInputs, initial_state, step
from ecu.modes import FAULT, IDLE, INIT, REENGAGE, TIP_IN, TIP_IN_BACKLASH, TIP_OUT

# 1500 rpm in 1st gear, 10 Nm, pedal 12.4 %: raw values as on the bus
BASE = EcuInputs(pedal_raw=31, engine_speed_raw=6000, engine_torque_raw=1100,
                 wheel_fl_raw=4841, wheel_fr_raw=4841, trans_speed_raw=6000, gear_raw=1)


def settle(cal, x=BASE, steps=20):
    st = initial_state(cal)
    for _ in range(steps):
        st, out = step(st, x, cal)
    return st, out


def run(cal, st, inputs):
    outs = []
    for x in inputs:
        st, out = step(st, x, cal)
        outs.append(out)
    return st, outs


def torque_for(pedal_raw):
    """Engine torque raw that follows the pedal as a real engine's does (1 Nm per pedal LSB
    above 12.4 %): a tip-in is only a tip-in if the torque moves with the pedal."""
    return BASE.engine_torque_raw + 10 * (pedal_raw - BASE.pedal_raw)


def accelerating(k, rate=1):
    """Wheel speeds rising by ``rate`` LSB per step (0.25 rad/s^2 per LSB/step at 10 ms)."""
    return replace(BASE, wheel_fl_raw=BASE.wheel_fl_raw + rate * k,
                   wheel_fr_raw=BASE.wheel_fr_raw + rate * k)


class TestStartUp:
    def test_init_until_histories_are_full_then_idle_at_full_clamp(self, cal):
        st = initial_state(cal)
        needed = len(st.wheel_hist)
        modes = []
        for _ in range(needed + 1):
            st, out = step(st, BASE, cal)
            modes.append(out.mode)
            assert out.clamp_force_req_raw == cal.clamp_max_raw
        assert modes[: needed - 1] == [INIT] * (needed - 1)
        assert modes[-1] == IDLE


class TestHandComputedTipIn:
    def test_exact_integers_through_the_first_control_steps(self, cal):
        st, out = settle(cal, accelerating(0))
        assert out.mode == IDLE
        # steady acceleration of 1 LSB per step: y = 2 LSB (sum) over 4 steps * 31.25 * ...
        seq = [accelerating(k) for k in range(1, 30)]
        st, outs = run(cal, st, seq[:8])
        y = outs[-1].accel_measured_raw
        assert y == (2 * cal.accel_window_steps * cal.accel_gain_q8 + 128) >> 8  # 250 mrad/s^2
        # pedal jump: 31 -> 60 -> 89 (+29 per step), torque follows
        g = cal.gear(1)
        x1 = replace(seq[8], pedal_raw=60, engine_torque_raw=1400)
        st, o1 = step(st, x1, cal)
        assert o1.mode == IDLE and st.debounce == 1
        x2 = replace(seq[9], pedal_raw=89, engine_torque_raw=1700)
        st, o2 = step(st, x2, cal)
        assert o2.mode == TIP_IN  # y_pre = 250 > 50: loaded driveline
        assert o2.gain_raw == cal.gain_tip_in == 2500
        tf_cnm = (1700 - 1000) * 10
        y2 = o2.accel_measured_raw
        tc0 = tf_cnm * 10_000 - ((y2 * g.ifn_q8 + 128) >> 8)  # bumpless: Tf - If*n*y, uNm
        integ = tc0 // 2500  # gain after the integrator: largest I with K*I <= Tc
        assert st.integ == integ
        assert st.tc_unm == integ * 2500
        expected_clamp = (st.tc_unm * cal.clamp_per_unm_q32 + (1 << 31)) >> 32
        assert o2.clamp_force_req_raw == expected_clamp < cal.clamp_max_raw
        assert o2.intervention == 1
        # next step: I += round(e * dt_q8 / 256) with e = u - y
        x3 = replace(seq[10], pedal_raw=118, engine_torque_raw=2000)
        st, o3 = step(st, x3, cal)
        e = o3.accel_desired_raw - o3.accel_measured_raw
        assert st.integ == integ + ((e * cal.dt_q8 + 128) >> 8)
        assert o3.clutch_torque_cmd_raw == (st.tc_unm * 6711 + (1 << 25)) >> 26


class TestModes:
    def events(self, cal, pedals, wheel_rate=1):
        st, _ = settle(cal, replace(accelerating(0), pedal_raw=pedals[0]))
        modes = []
        for k, p in enumerate(pedals, start=1):
            x = replace(accelerating(k * (1 if wheel_rate >= 0 else -1), abs(wheel_rate)),
                        pedal_raw=p, engine_torque_raw=torque_for(p))
            if wheel_rate < 0:
                x = replace(x, wheel_fl_raw=BASE.wheel_fl_raw - k,
                            wheel_fr_raw=BASE.wheel_fr_raw - k)
            st, out = step(st, x, cal)
            modes.append(out.mode)
        return modes

    def test_slow_press_is_no_event(self, cal):
        pedals = [31 + k // 2 for k in range(100)]  # 0.2 % per step = 20 %/s
        assert set(self.events(cal, pedals)) == {IDLE}

    def test_tip_in_on_accelerating_car_selects_tip_in(self, cal):
        pedals = [31] * 5 + [31 + 25 * k for k in range(1, 6)] + [156] * 10
        assert TIP_IN in self.events(cal, pedals)
        assert TIP_IN_BACKLASH not in self.events(cal, pedals)

    def test_tip_in_on_decelerating_car_selects_backlash_mode(self, cal):
        pedals = [31] * 5 + [31 + 25 * k for k in range(1, 6)] + [156] * 10
        modes = self.events(cal, pedals, wheel_rate=-1)
        assert TIP_IN_BACKLASH in modes and TIP_IN not in modes

    def test_tip_out(self, cal):
        pedals = [156] * 5 + [156 - 25 * k for k in range(1, 6)] + [31] * 10
        assert TIP_OUT in self.events(cal, pedals)

    def test_pedal_noise_does_not_toggle(self, cal):
        pedals = [31 + (k % 3) - 1 for k in range(200)]  # +-1 LSB
        assert set(self.events(cal, pedals)) == {IDLE}

    def test_single_spike_is_debounced(self, cal):
        pedals = [31] * 10 + [60] + [31] * 10
        assert set(self.events(cal, pedals)) == {IDLE}

    def test_event_runs_control_then_reengages_then_idles(self, cal):
        pedals = [31] * 5 + [31 + 25 * k for k in range(1, 6)] + [156] * 200
        modes = self.events(cal, pedals)
        first = [m for i, m in enumerate(modes) if i == 0 or modes[i - 1] != m]
        assert first == [IDLE, TIP_IN, REENGAGE, IDLE]


class TestFaults:
    def test_invalid_pedal_during_transient_goes_to_fault_and_returns_clamp_smoothly(self, cal):
        st, _ = settle(cal, accelerating(0))
        k = 0
        for p in [31 + 25 * j for j in range(1, 5)]:
            k += 1
            st, out = step(st, replace(accelerating(k), pedal_raw=p,
                                       engine_torque_raw=torque_for(p)), cal)
        assert out.mode in (TIP_IN, TIP_IN_BACKLASH)
        assert out.clamp_force_req_raw < cal.clamp_max_raw
        before = out.clamp_force_req_raw
        k += 1
        st, out = step(st, replace(accelerating(k), pedal_raw=255, pedal_ok=False), cal)
        assert out.mode == FAULT and out.fault_pedal == 1
        assert out.clamp_force_req_raw == min(before + cal.clamp_ramp_raw, cal.clamp_max_raw)
        assert out.intervention == (1 if out.clamp_force_req_raw < cal.clamp_max_raw else 0)
        clamps = [out.clamp_force_req_raw]
        for _ in range(cal.clamp_max_raw // cal.clamp_ramp_raw + 1):
            k += 1
            st, out = step(st, replace(accelerating(k), pedal_ok=False), cal)
            clamps.append(out.clamp_force_req_raw)
        assert clamps[-1] == cal.clamp_max_raw
        assert all(b - a <= cal.clamp_ramp_raw for a, b in zip(clamps, clamps[1:], strict=False))

    def test_recovers_after_a_run_of_good_cycles(self, cal):
        st, _ = settle(cal)
        st, out = step(st, replace(BASE, wheels_ok=False), cal)
        assert out.mode == FAULT and out.fault_wheel_speed == 1
        modes = []
        for _ in range(cal.recover_steps + 1):
            st, out = step(st, BASE, cal)
            modes.append(out.mode)
        assert modes[: cal.recover_steps - 1] == [FAULT] * (cal.recover_steps - 1)
        assert modes[cal.recover_steps - 1] == IDLE

    def test_no_event_is_acted_on_while_in_fault(self, cal):
        st, _ = settle(cal)
        st, _ = step(st, replace(BASE, engine_ok=False), cal)
        for p in (60, 89, 118, 147):
            st, out = step(st, replace(BASE, pedal_raw=p, engine_ok=False), cal)
            assert out.mode == FAULT and out.clamp_force_req_raw == cal.clamp_max_raw

    def test_invalid_gradient_only_flags(self, cal):
        st, _ = settle(cal)
        st, out = step(st, replace(BASE, grade_ok=False, grade_raw=-32768), cal)
        assert out.mode == IDLE and out.fault_gradient == 1

    def test_unknown_gear_never_intervenes(self, cal):
        st, _ = settle(cal, replace(BASE, gear_raw=0))
        for p in [31 + 25 * j for j in range(1, 6)]:
            st, out = step(st, replace(BASE, gear_raw=0, pedal_raw=p,
                                       engine_torque_raw=torque_for(p)), cal)
            assert out.mode == IDLE and out.clamp_force_req_raw == cal.clamp_max_raw


class TestPlausibility:
    """A pedal event the engine torque does not follow is a faulty or forged pedal: the ECU
    stays at full clamp and counts it (CLUTCH_SEC_DIAG.ImplausibleEvents)."""

    def test_a_pedal_step_without_torque_is_no_tip_in(self, cal):
        st, _ = settle(cal, accelerating(0))
        pedals = [31 + 25 * k for k in range(1, 6)] + [156] * 20
        outs = []
        for k, p in enumerate(pedals, start=1):
            st, out = step(st, replace(accelerating(k), pedal_raw=p), cal)  # torque flat
            outs.append(out)
        assert {o.mode for o in outs} == {IDLE}
        assert all(o.clamp_force_req_raw == cal.clamp_max_raw for o in outs)
        assert outs[-1].implausible_events == 1  # one pedal event, counted once

    def test_the_same_step_with_the_torque_following_is_a_tip_in(self, cal):
        st, _ = settle(cal, accelerating(0))
        modes = []
        for k, p in enumerate([31 + 25 * k for k in range(1, 6)], start=1):
            st, out = step(st, replace(accelerating(k), pedal_raw=p,
                                       engine_torque_raw=torque_for(p)), cal)
            modes.append(out.mode)
        assert {TIP_IN, TIP_IN_BACKLASH} & set(modes) and out.implausible_events == 0

    def test_a_torque_that_moves_too_little_is_not_enough(self, cal):
        st, _ = settle(cal, accelerating(0))
        small = cal.torque_follow_cnm // 10 - 1  # raw 0.1 Nm: just under the threshold
        modes = []
        for k, p in enumerate([31 + 25 * k for k in range(1, 6)], start=1):
            x = replace(accelerating(k), pedal_raw=p,
                        engine_torque_raw=BASE.engine_torque_raw + small * min(k, 1))
            st, out = step(st, x, cal)
            modes.append(out.mode)
        assert set(modes) == {IDLE}


class TestInvalidInputsNeverEnter:
    """An invalid input is neither used nor remembered: its history holds the last valid
    value, so a garbage reading during a fault leaves no trace once the input is good."""

    def test_garbage_wheel_speeds_during_a_fault_leave_no_acceleration_behind(self, cal):
        st, out0 = settle(cal, BASE, steps=40)
        garbage = replace(BASE, wheel_fl_raw=60000, wheel_fr_raw=60000, wheels_ok=False)
        for _ in range(3):
            st, out = step(st, garbage, cal)
            assert out.mode == FAULT
        st, out = step(st, BASE, cal)
        assert abs(out.accel_measured_raw - out0.accel_measured_raw) <= 1

    def test_a_garbage_pedal_during_a_fault_is_no_pedal_event_after_it(self, cal):
        st, _ = settle(cal, BASE, steps=40)
        for _ in range(3):
            st, _ = step(st, replace(BASE, pedal_raw=250, pedal_ok=False), cal)
        modes = []
        for _ in range(cal.recover_steps + 20):
            st, out = step(st, BASE, cal)
            modes.append(out.mode)
        assert modes[-1] == IDLE and not {TIP_IN, TIP_IN_BACKLASH, TIP_OUT} & set(modes)

    def test_without_a_valid_gear_there_is_no_desired_acceleration(self, cal):
        st, out = settle(cal, BASE, steps=40)
        assert out.accel_desired_raw != 0
        st, out = step(st, replace(BASE, trans_ok=False), cal)
        assert out.accel_desired_raw == 0 and out.mode == FAULT


class TestFaultDuringAnEvent:
    def test_a_fault_mid_event_drops_the_intervention_and_ramps_back_to_full(self, cal):
        st, _ = settle(cal, replace(accelerating(0), pedal_raw=31), steps=20)
        k = 0
        for k, p in enumerate([31 + 25 * i for i in range(1, 6)] + [156] * 5, start=1):
            st, out = step(st, replace(accelerating(k), pedal_raw=p,
                                       engine_torque_raw=torque_for(p)), cal)
        assert out.mode in (TIP_IN, TIP_IN_BACKLASH) and out.clamp_force_req_raw < \
            cal.clamp_max_raw
        low = out.clamp_force_req_raw
        seen = []
        for j in range(1, 40):
            st, out = step(st, replace(accelerating(k + j), pedal_raw=156,
                                       engine_torque_raw=torque_for(156), engine_ok=False), cal)
            seen.append(out)
        assert all(o.mode == FAULT and o.gain_raw == 0 and o.clutch_torque_cmd_raw == 0
                   for o in seen)
        clamps = [low] + [o.clamp_force_req_raw for o in seen]
        rises = [b - a for a, b in zip(clamps, clamps[1:], strict=False)]
        assert all(0 <= r <= cal.clamp_ramp_raw for r in rises)
        assert clamps[-1] == cal.clamp_max_raw
        assert st.integ == 0 and st.tc_unm == 0 and not st.ramping and not st.feedforward
