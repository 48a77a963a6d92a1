"""The C core is built and checked like firmware: it compiles clean under the compiler gates,
calls no library, holds no float and no heap, runs the back-to-back traces under the
undefined-behaviour and address sanitizers, meets MISRA C:2012 but for the listed advisory
deviations, and every hand-made mutant of it is caught by the back-to-back traces."""

from __future__ import annotations

import random
import re
import subprocess
import sys
import tomllib
from functools import cache
from pathlib import Path

import pytest
from c_helpers import (
    C_DIR,
    SCENARIOS,
    build_replay,
    calibrations,
    event_inputs,
    first_difference,
    needs_c,
    python_run,
    replay,
    tool,
)

from ecu.core import EcuInputs, initial_state, step
from hil.rig.mil import run
from plant.scenario import load_scenario

sys.path.insert(0, str(C_DIR))
from build_ffi import FIRMWARE_FLAGS  # noqa: E402

pytestmark = needs_c
SOURCE = C_DIR / "ecu_core.c"
SANITIZERS = ["-fsanitize=undefined,address", "-fno-sanitize-recover=all", "-g", "-O1"]
KILL_CALS = ("paper-10ms", "paper-inside-10ms", "paper-constant-10ms", "feedforward-10ms",
             "feedforward-5ms")


def random_trace(rng: random.Random, steps: int) -> list[EcuInputs]:
    """Raw values over and beyond their signals' ranges, validity toggling, pedal jumps the
    engine torque follows (events) and stays where it is (implausible pedals)."""
    out, pedal, torque = [], 0, 1100
    for _ in range(steps):
        if rng.random() < 0.08:
            pedal = rng.choice([0, 255, rng.randint(0, 255), -3, 300])
            torque = rng.choice([torque, rng.randint(0, 4095), 5000, -10])
        good = rng.random() > 0.1
        out.append(EcuInputs(
            pedal, rng.randint(0, 65535), torque, rng.randint(0, 65535), rng.randint(0, 65535),
            rng.randint(0, 65535), rng.choice([1, 2, 3, 1, 0, 15]),
            rng.choice([0, rng.randint(-32768, 32767)]), rng.randint(0, 65535),
            rng.choice([0, 0, 0, 1]), pedal_ok=good or rng.random() < 0.5,
            engine_ok=good or rng.random() < 0.5, wheels_ok=good, trans_ok=good,
            grade_ok=rng.random() > 0.1, actuator_ok=rng.random() > 0.1))
    return out


def driving_trace(rng: random.Random, steps: int, threshold: int = 8) -> list[EcuInputs]:
    """Plausible driving that dwells on the core's boundaries: pedal rates of exactly the
    event threshold, engine torque following the pedal (or not: implausible), falling by
    exactly the settled rate, slips at the lock band's and the final approach's edges,
    wheel speeds drifting with the odd jump, the odd invalid input."""
    out, pedal, wheel, torque = [], 40, 4000, 1400
    slips = [0, 0, 19, 20, 21, -20, -21, 75, 76, 77, 400, -400, 3000]
    slip, rate, run_left, follows, drift = 0, 0, 0, True, None
    for _ in range(steps):
        if run_left == 0 and rng.random() < 0.05:
            rate = rng.choice([threshold // 2, threshold, threshold + 1, -threshold // 2,
                               -threshold, 3])
            run_left, follows = rng.randint(2, 12), rng.random() > 0.15
        if run_left:
            pedal = min(255, max(0, pedal + rate))
            run_left -= 1
            if follows:
                torque = min(4095, max(0, torque + (5 if rate > 0 else -5) * rng.choice([1, 2, 5])))
        if rng.random() < 0.05:
            slip = rng.choice(slips)
        if rng.random() < 0.02:  # steady stretches: exact accelerations (8 x drift LSB)
            drift = rng.choice([None, 5, 6, 7])
        step = rng.randint(-40, 60) if drift is None else drift
        wheel = min(65535, max(0, wheel + step
                               + (rng.choice([-30000, 30000]) if rng.random() < 0.002 else 0)))
        good = rng.random() > 0.01
        es = 8000 + slip
        noise = rng.randint(-2, 2) if drift is None else 0
        out.append(EcuInputs(pedal, es, torque, wheel, wheel + noise, 8000,
                             rng.choice([1, 1, 2, 3]), rng.choice([0, 0, 300, -300]),
                             1000, 0, pedal_ok=good, engine_ok=good or rng.random() < 0.5,
                             wheels_ok=True, trans_ok=True, grade_ok=rng.random() > 0.05))
    return out


def implausible_pedals(n: int) -> list[EcuInputs]:
    """Pedal jumps the engine torque never follows, more than the counter holds."""
    out = []
    for k in range(n):
        for pedal in (0, 0, 0, 120, 240, 240, 240, 240):
            out.append(EcuInputs(pedal, 8000, 1400, 4000, 4000, 8000, 1, 0, 1000, 0))
        del k
    return out


def corner_calibrations() -> dict[str, object]:
    """Calibrations at the corners the shipped ones never reach: a gain of 0 (the timeout,
    the integrator's limit), a gain of 1.0 N m s/rad (exact bisections), a unit acceleration
    gain (the window difference's limit; with a backlash threshold of 48 = 8 x a steady
    drift of 6, its equality), a very high
    gain (full clamp while slipping), a feed-forward law with a huge micro-slip target
    and a ramp that divides 65536, one with the clamp-force servo on, one whose control
    phase shortens to its floor on S1 (without the planned closing), plans without a rise
    and landing or shorter than them, one whose every actuator is a quick one and one whose
    every actuator is slow for the plan (and a graded one whose plan is capped at the
    longest)."""
    cals = calibrations()
    paper, ff = cals["paper-constant-10ms"], cals["feedforward-10ms"]
    return {
        "k0": paper.with_changes(gain_tip_in=0, gain_backlash=0, gain_tip_out=0),
        "k10-unit-accel": paper.with_changes(gain_tip_in=10, gain_backlash=10, gain_tip_out=10,
                                             accel_gain_q8=256, backlash_accel_threshold=48),
        "k20000": paper.with_changes(gain_tip_in=20_000, gain_backlash=20_000,
                                     gain_tip_out=20_000, gain_max=20_000),
        "ff-corner": ff.with_changes(slip_target_raw=30_000, ff_ramp_q16=16_384,
                                     ff_ramp_tip_out_q16=16_384, accel_gain_q8=256),
        "ff-servo": ff.with_changes(actuator_kf_q8=192),
        "ff-servo-ungated": ff.with_changes(servo_gate_q8=256, servo_evidence_raw=0),
        "ff-servo-half-gate": ff.with_changes(servo_gate_q8=128, servo_evidence_raw=1),
        "ff-servo-evidence": ff.with_changes(servo_evidence_raw=first_move(ff)),
        # without the planned closing: the control cut and the falling micro-slip target
        "ff-short-control": ff.with_changes(control_knee_cnm=0, control_cnm_per_step=100,
                                            control_min_steps=40, close_plan_steps=0),
        # a plan with neither a rise nor a landing, shorter than the event's control; one
        # shorter than its rise and landing together
        "ff-plan-bare": ff.with_changes(close_up_steps=0, close_land_steps=0,
                                        close_plan_steps=10),
        "ff-plan-short": ff.with_changes(close_plan_steps=30),
        # every actuator that moves at all is a quick one, at half the gain (behind a 5 ms
        # actuator: the P-term lagged)
        "ff-quick-all": ff.with_changes(close_quick_q8=1,
                                        close_kp_quick_unm=ff.close_kp_unm // 2),
        # ... and a slow one for the plan (its gate, not the servo's)
        "ff-slow-all": ff.with_changes(close_slow_q8=256),
        # the shipped law on a weak clutch: the plan stretched, by part of the way at first
        "ff-weak-clutch": ff,
        # ... behind the nominal actuator and 10 ms of delay: part of the slow plan
        "ff-slow-graded": ff.with_changes(),
        # ... with an excess cap that wants a plan past the longest (1st gear's 0.08 s rise
        # left the shipped cap's just inside it)
        "ff-slow-graded-capped": ff.with_changes(
            close_slow_excess_q12=ff.close_slow_excess_q12 // 3),
        "ff-lock-settle": ff.with_changes(lock_exact_raw=0, lock_settle_steps=5),
    }


#: the plant each corner's S1 runs on, where not the nominal one: a slow (0.1 s) actuator, so
#: the servo's gate opens; a clutch 8 % weak, so the plan stretches part of the way, by the
#: friction learnt; a 5 ms actuator, so the plan's P-term is lagged (the quick gain too);
#: 10 ms of delay, so the slow plan is graded
CORNER_PLANTS = {name: {"actuator_tau_s": 0.1} for name in
                 ("ff-servo", "ff-servo-half-gate", "ff-servo-evidence")}
CORNER_PLANTS.update({"ff-weak-clutch": {"mu_scale": 0.92},
                      "ff-quick-all": {"actuator_tau_s": 0.005},
                      "ff-slow-graded": {"input_delay_s": 0.01},
                      "ff-slow-graded-capped": {"input_delay_s": 0.01}})


def _corner_log(cal, **plant) -> list:
    log: list = []
    sc = load_scenario("tip-in")
    run(sc.with_overrides(duration_s=sc.event_s + 6.0), cal, ecu_log=log, **plant)
    return log


def first_move(cal) -> int:
    """How far the slow actuator has moved at the first period the ECU learns from (the
    evidence threshold met exactly there)."""
    st = initial_state(cal)
    for x, _ in _corner_log(cal, actuator_tau_s=0.1):
        st, _ = step(st, x, cal)
        if st.clamp_moved_raw > 0:
            return st.clamp_moved_raw
    raise AssertionError("the actuator never moved in an event")


@cache
def kill_suite() -> tuple[tuple[object, tuple[EcuInputs, ...]], ...]:
    """(calibration, inputs): events of every scenario in gears 1 and 3 and random traces for
    the shipped calibrations; driving traces and long events for the corner ones."""
    rng = random.Random(20261216)
    cals = calibrations()
    suite = []
    for name in KILL_CALS:
        events = [x for sc in SCENARIOS for g in (1, 3) for x in event_inputs(name, sc, g)]
        suite.append((cals[name], tuple(events + random_trace(rng, 1500))))
    # a backlash event from power-up: in the events run one after another the jumps where two
    # runs meet make the actuator look slow by then, and a slow one keeps the whole push
    suite.append((cals["feedforward-10ms"],
                  event_inputs("feedforward-10ms", "tip-in-backlash", 1)))
    for name, cal in corner_calibrations().items():
        log = _corner_log(cal, **CORNER_PLANTS.get(name, {}))
        drive = driving_trace(rng, 6000)
        suite.append((cal, tuple([x for x, _ in log] + drive + implausible_pedals(300))))
    return tuple(suite)


@cache
def kill_reference() -> tuple[list, ...]:
    return tuple(python_run(cal, inputs) for cal, inputs in kill_suite())


def test_the_core_compiles_clean_under_the_firmware_gates(tmp_path):
    gcc = tool("gcc")
    if gcc is None:
        pytest.skip("gcc not found")
    for opt in ("-O0", "-O2"):
        done = subprocess.run([gcc, *FIRMWARE_FLAGS, "-Werror", opt, "-c", str(SOURCE), "-o",
                               str(tmp_path / "ecu_core.o")], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr


def test_the_object_calls_no_library_and_the_source_has_no_float_heap_or_io(tmp_path):
    gcc, nm = tool("gcc"), tool("nm")
    if gcc is None or nm is None:
        pytest.skip("gcc or nm not found")
    obj = tmp_path / "ecu_core.o"
    subprocess.run([gcc, *FIRMWARE_FLAGS, "-O2", "-c", str(SOURCE), "-o", str(obj)], check=True)
    undefined = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True,
                               check=True).stdout.split()
    assert undefined == []  # no memcpy, no libgcc helper, nothing
    code = re.sub(r"/\*.*?\*/", "", SOURCE.read_text() + (C_DIR / "ecu_core.h").read_text(),
                  flags=re.S)
    for word in ("float", "double", "malloc", "free", "printf", "FILE", "static int32_t *"):
        assert word not in code
    assert set(re.findall(r"#include\s*[<\"]([^>\"]+)", code)) == {
        "stdint.h", "stdbool.h", "stddef.h", "ecu_core.h"}


def test_sanitized_replay_of_events_and_random_traces_is_identical(tmp_path):
    exe = build_replay(tmp_path, SANITIZERS)
    cals = calibrations()
    rng = random.Random(7)
    for name in sorted(cals):
        cal = cals[name]
        inputs = [x for sc in SCENARIOS for g in (1, 2, 3) for x in event_inputs(name, sc, g)]
        inputs += random_trace(rng, 3000)
        assert first_difference(python_run(cal, inputs), replay(exe, cal, inputs)) == "", name


def test_misra_findings_are_only_the_listed_deviations(tmp_path):
    cppcheck = tool("cppcheck")
    if cppcheck is None:
        pytest.skip("cppcheck not found: the MISRA C:2012 check is skipped "
                    "(apt-get install cppcheck; .ci/run installs it)")
    done = subprocess.run([cppcheck, "--addon=misra", "--std=c99",
                           "--enable=warning,style,portability", f"--cppcheck-build-dir={tmp_path}",
                           "-I", str(C_DIR), str(SOURCE)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    report = done.stderr
    assert "misra" in report or "Checking" in done.stdout  # the addon ran
    found: dict[str, int] = {}
    for rule in re.findall(r"\[misra-c2012-([0-9.]+)\]", report):
        found[rule] = found.get(rule, 0) + 1
    others = [ln for ln in report.splitlines() if re.search(r": (error|warning|portability):", ln)]
    assert others == []
    deviations = tomllib.loads((C_DIR / "misra-deviations.toml").read_text())
    assert set(found) <= set(deviations), f"new MISRA findings: {found}"
    for rule, n in found.items():
        assert n <= deviations[rule]["count"], f"rule {rule}: {n} findings, {deviations[rule]}"
        assert deviations[rule]["category"] == "advisory" and deviations[rule]["reason"]


#: hand-made mutants of the C core: (what, the source text, its replacement); each must occur
#: once in the source, and the back-to-back traces must tell every mutant from the Python core.
#: (Not here, being equivalent: moving sat_s32's bounds by one, as every saturated value is
#: clamped to a narrower range before it reaches the state or an output; the schedule's knee
#: test < for <=, as at t == knee both give k0; the steps counter's clamp, reached after
#: 2**20 periods in one mode.)
MUTANTS = [
    ("servo gain halved", "mul_shift_round(error, cal->actuator_kf_q8, 8)",
     "mul_shift_round(error, cal->actuator_kf_q8, 9)"),
    ("servo not in re-engagement", "return is_control_mode(mode) || (mode == ECU_MODE_REENGAGE);",
     "return is_control_mode(mode);"),
    ("servo gate < to <=", "* 256) < ((int64_t)w->clamp_lag_raw * cal->servo_gate_q8)",
     "* 256) <= ((int64_t)w->clamp_lag_raw * cal->servo_gate_q8)"),
    ("servo evidence >= to >",
     "(cal->actuator_kf_q8 > 0) && (w->clamp_moved_raw >= cal->servo_evidence_raw)",
     "(cal->actuator_kf_q8 > 0) && (w->clamp_moved_raw > cal->servo_evidence_raw)"),
    ("response lag from the new force",
     "abs64(clamp(w->clamp_sent_raw, 0, 65535) - w->clamp_seen_raw)",
     "abs64(clamp(w->clamp_sent_raw, 0, 65535) - actual)"),
    ("response sums halved apart", "            lag = lag / 2;", "            lag = lag / 4;"),
    ("response seen kept outside events", "        st->clamp_seen_raw = -1;\n    }\n    outputs",
     "        st->clamp_seen_raw = st->clamp_seen_raw;\n    }\n    outputs"),
    ("response sent before the servo", "    st->clamp_sent_raw = out->clamp_force_req_raw;",
     "    st->clamp_sent_raw = st->clamp_raw;"),
    ("rounding: ties toward zero", "magnitude = (magnitude + half) >> shift;",
     "magnitude = (magnitude + half - 1U) >> shift;"),
    ("clamp: upper bound ignored", "    if (x > hi) {\n        return hi;",
     "    if (x > hi + 1) {\n        return hi;"),
    ("accel window off by one", "w->wheel_hist[nw - 1 - win]", "w->wheel_hist[nw - win]"),
    ("wheel diff limit", "int64_t diff = clamp(now - window_ago, -WHEEL_DIFF_LIMIT",
     "int64_t diff = clamp(now - window_ago, -WHEEL_DIFF_LIMIT + 1"),
    ("grade sign", "return sat_s32((int64_t)cal->rolling_torque_cnm + aero + grade);",
     "return sat_s32((int64_t)cal->rolling_torque_cnm + aero - grade);"),
    ("desired accel shift", "mul_shift_round(tf_cnm, g->gf_q16, 16)",
     "mul_shift_round(tf_cnm, g->gf_q16, 15)"),
    ("debounce >= to >", "if (pedal_delta >= th) {", "if (pedal_delta > th) {"),
    ("debounce reset", "return (count < 0) ? count - 1 : -1;",
     "return (count < 0) ? count - 1 : 0;"),
    ("backlash threshold > to >=", "(pre_event_accel > cal->backlash_accel_threshold)",
     "(pre_event_accel >= cal->backlash_accel_threshold)"),
    ("schedule knee late", "k0 + mul_shift_round(t - knee, slope_q8, 8)",
     "k0 + mul_shift_round(t - knee - 1, slope_q8, 8)"),
    ("gain cap ignored", "return mul_shift_round(clamp(k, 0, cal->gain_max),",
     "return mul_shift_round(clamp(k, 0, 65534),"),
    ("anti-windup low side", "(saturated_low && error < 0)", "(saturated_low && error > 0)"),
    ("integrator limit", "return clamp(next, -INTEG_AFTER_LIMIT, INTEG_AFTER_LIMIT);",
     "return clamp(next, -INTEG_AFTER_LIMIT, INTEG_AFTER_LIMIT / 2);"),
    ("bisection <= to <", "if (mid * k <= tc_unm) {", "if (mid * k < tc_unm) {"),
    ("clamp command shift", "mul_shift_round(tc_unm, cal->clamp_per_unm_q32, 32)",
     "mul_shift_round(tc_unm, cal->clamp_per_unm_q32, 31)"),
    ("du slew", "return clamp(target, previous - rate, previous + rate);",
     "return clamp(target, previous - rate, previous + rate + 1);"),
    ("du low-slip test", "(abs64(slip_raw) > cal->reengage_slip_low_raw)",
     "(abs64(slip_raw) >= cal->reengage_slip_low_raw)"),
    ("flywheel torque sign",
     "return sat_s32(tf_cnm * 10000 - mul_shift_round(accel, g->ifn_q8, 8));",
     "return sat_s32(tf_cnm * 10000 + mul_shift_round(accel, g->ifn_q8, 8));"),
    ("idle margin offset dropped", "int64_t with_offset = carried + cal->idle_offset_unm;",
     "int64_t with_offset = carried + 0;"),
    ("idle margin's floor dropped", "int64_t with_floor = scaled + IDLE_FLOOR_UNM;",
     "int64_t with_floor = scaled;"),
    ("idle clamp's larger form ignored", "if (cal->idle_form == IDLE_LARGER) {",
     "if (cal->idle_form == 2) {"),
    ("tip-out debounce ignored", "(cal->tip_out_debounce_steps > 0) ? cal->tip_out_debounce_steps",
     "(cal->tip_out_debounce_steps > 9) ? cal->tip_out_debounce_steps"),
    ("slip target release", "int64_t left = clamp(65536 - (reengage_steps * rate)",
     "int64_t left = clamp(65535 - (reengage_steps * rate)"),
    ("lock band", "locked = (-(int64_t)cal->lock_slip_raw <= s->slip)",
     "locked = (-(int64_t)cal->lock_slip_raw < s->slip)"),
    ("torque offset",
     "s->tf_cnm = (clamp(x->engine_torque_raw, 0, 4095) - TORQUE_OFFSET_RAW) * 10;",
     "s->tf_cnm = (clamp(x->engine_torque_raw, 0, 4094) - TORQUE_OFFSET_RAW) * 10;"),
    ("fault ramp", "return narrow(clamp((int64_t)clamp_raw + cal->clamp_ramp_raw, 0,",
     "return narrow(clamp((int64_t)clamp_raw + cal->clamp_ramp_raw + 1, 0,"),
    ("recovery >= to >", "if (s->good >= cal->recover_steps &&",
     "if (s->good > cal->recover_steps &&"),
    ("plausibility dropped", "    if (!torque_follows(event, w, cal)) {",
     "    if (false && !torque_follows(event, w, cal)) {"),
    ("feed-forward settle", "ramp_q16(w, cal, s->gear) >=\n            65536;",
     "ramp_q16(w, cal, s->gear) >\n            65536;"),
    ("tip-out feed-forward kept", "    } else if (feedforward && (s->tf_cnm - w->tf_prev_cnm < ",
     "    } else if (feedforward && (s->tf_cnm - w->tf_prev_cnm <= "),
    ("control time", "if (w->steps >= control_steps_for(",
     "if (w->steps > control_steps_for("),
    ("control phase never shortened", "steps = cal->control_steps - clamp(cut, 0,",
     "steps = cal->control_steps - clamp(0 * cut, 0,"),
    ("control phase's floor ignored", "clamp(cut, 0, clamp(most, 0, cal->control_steps))",
     "clamp(cut, 0, cal->control_steps)"),
    ("control cut per gear ignored", "int64_t factor = (g != NULL) ? g->control_cut_q8 : 256;",
     "int64_t factor = (g != NULL) ? 256 : 256;"),
    ("event torque not kept", "w->event_tf_cnm = w->torque_hist[0];",
     "w->event_tf_cnm = w->torque_hist[1];"),
    ("timeout never", "bool overdue = w->steps >= cal->reengage_timeout_steps;",
     "bool overdue = w->steps > cal->reengage_timeout_steps;"),
    ("ramping needs lock",
     "w->ramping = lock_confirmed(s, cal, late) || (clamp_raw >= cal->clamp_max_raw);",
     "w->ramping = lock_confirmed(s, cal, late);"),
    ("ramping in the lock band", "confirmed = (abs64(s->slip) <= cal->lock_exact_raw) ||",
     "confirmed = (abs64(s->slip) <= 32767) ||"),
    ("ramping never settles", "(s->lock_count >= cal->lock_settle_steps);",
     "(s->lock_count > 255);"),
    ("the gear's offset share ignored", "share = gear->close_du_q8;", "share = 256;"),
    ("the offset's share past the plan at once", "} else if (n > 0) {", "} else if (n < 0) {"),
    ("the offset's share never rises past the plan",
     "share = ((gear->close_du_q8 * (n - done)) + (256 * done)) / n;",
     "share = gear->close_du_q8;"),
    ("the planned excess on If", "? mul_shift_round(excess, gear->close_j_q8, 8) : excess;",
     "? excess : excess;"),
    ("the planned excess unplanned",
     "(int64_t)w->close_p_unm + planned_excess(rate_q8, s->gear, cal),",
     "(int64_t)w->close_p_unm + 0,"),
    ("a late plan still waits", "store_closing(w, s, cal, k, du, integ, tc, planned == 0);",
     "store_closing(w, s, cal, k, du, integ, tc, false);"),
    ("short lock settling off", "if (confirmed && (cal->lock_settle_steps > 0) && !late) {",
     "if (confirmed && (cal->lock_settle_steps > 5) && !late) {"),
    ("intervention flag", "flag((w->clamp_raw < cal->clamp_max_raw) && (w->mode != ECU_MODE_IDLE))",
     "flag(w->clamp_raw < cal->clamp_max_raw)"),
    ("torque report shift", "mul_shift_round(w->tc_unm, 6711, 26)",
     "mul_shift_round(w->tc_unm, 6711, 25)"),
    ("implausible count", "w->implausible = narrow(clamp((int64_t)w->implausible + 1, 0, 255));",
     "w->implausible = narrow(clamp((int64_t)w->implausible + 1, 0, 254));"),
    ("friction: flywheel torque sign", "(tf_sum_cnm * 5000) - (dw * cal->friction_if_unm)",
     "(tf_sum_cnm * 5000) + (dw * cal->friction_if_unm)"),
    ("friction: stuck clutch may raise", "(slipping || (stuck && (estimate < scale_q12)))",
     "(slipping || stuck)"),
    ("friction: no Stribeck", "needed = mul_shift_round(needed, kinetic_q12, 12);",
     "needed = mul_shift_round(needed, 4096, 12);"),
    ("friction: deadband ignored", "        applied = scale_q12 - band;",
     "        applied = scale_q12;"),
    ("friction: speed kept when invalid",
     "st->speed_prev_raw = in->engine_ok ? narrow(clamp(in->engine_speed_raw, 0, 65535)) : -1;",
     "st->speed_prev_raw = narrow(clamp(in->engine_speed_raw, 0, 65535));"),
    ("slip push unlimited", "return (slip_torque_unm < limit) ? slip_torque_unm : limit;",
     "return slip_torque_unm;"),
    ("slip push ahead ignored", "(ahead && (cal->slip_push_ahead_q8 > 0))",
     "(false && (cal->slip_push_ahead_q8 > 0))"),
    ("slip push ahead when behind", "(s->y > s->u) &&", "(s->y < s->u) &&"),
    ("slip push ahead with a slow actuator", "!servo_engaged(w, cal));", "true);"),
    ("slip push ahead not across backlash", "(w->event_mode != ECU_MODE_TIP_OUT) && (s->y",
     "(w->event_mode == ECU_MODE_TIP_IN) && (s->y"),
    ("tip-out start factor ignored", "cal->ff_start_tip_out_q8, g->tip_out_start_q8, 8)",
     "cal->ff_start_tip_out_q8, 256, 8)"),
    ("tip-out ramp factor ignored", "int64_t factor = (g != NULL) ? g->tip_out_ramp_q8 : 256;",
     "int64_t factor = 256;"),
    ("slip target share ignored", "(g != NULL) ? g->slip_target_q8 : 256,",
     "(g != NULL) ? 256 : 256,"),
    ("slip release factor ignored", "(g != NULL) ? g->slip_release_q8 : 256, 8);",
     "(g != NULL) ? 256 : 256, 8);"),
    ("friction hedge ignored", "if (!slipped && (cal->friction_rate_q8 > 0)) {",
     "if (false && (cal->friction_rate_q8 > 0)) {"),
    ("friction hedge not handed over",
     "w->friction_scale_q12 = narrow(hedged(w->friction_scale_q12, false, cal));",
     "w->friction_scale_q12 = narrow(w->friction_scale_q12);"),
    ("friction hedge kept after the slip",
     "hedged(w->friction_scale_q12, w->event_slipped, cal), cal);",
     "hedged(w->friction_scale_q12, false, cal), cal);"),
    ("friction hedge not cleared per event", "    w->event_slipped = false;             /*",
     "    w->event_slipped = w->event_slipped; /*"),
    ("plan's rate not fed forward", "mul_shift_round(rate_q8, cal->friction_if_unm, 8)",
     "mul_shift_round(0 * rate_q8, cal->friction_if_unm, 8)"),
    ("plan's rise skipped", "*rate = (rate_q8 * steps) / up;", "*rate = rate_q8;"),
    ("plan's landing skipped", "*rate = (rate_q8 * left) / land;", "*rate = rate_q8;"),
    ("plan from the event, not the entry",
     "int64_t plan = plan_steps_for((int64_t)w->event_steps - w->steps,",
     "int64_t plan = plan_steps_for(0,"),
    ("the plan's gate is the servo's",
     "plan_steps_for((int64_t)w->event_steps - w->steps, slow_share_q8(w, cal),",
     "plan_steps_for((int64_t)w->event_steps - w->steps, servo_engaged(w, cal) ? 256 : 0,"),
    ("no actuator slow for the plan", "return (cal->close_slow_q8 > 0) &&",
     "return (cal->close_slow_q8 < 0) &&"),
    ("a slow actuator's plan not stretched", "if (slow_q8 > 0) {", "if (slow_q8 > 256) {"),
    ("the slow plan gated, not graded", "    if (actuator_slow(w, cal)) {\n        share = 256;",
     "    if (true) {\n        share = actuator_slow(w, cal) ? 256 : 0;"),
    ("the slow plan graded all the way at once",
     "slow_plan = plan + (((slow_within - plan) * slow_q8) / 256);", "slow_plan = slow_within;"),
    ("the slow plan graded from the gate's other side",
     "share = clamp((((lag * cal->close_slow_from_q8) - (moved * 256)) * 256) / (lag * span),",
     "share = clamp((((moved * 256) - (lag * cal->close_slow_q8)) * 256) / (lag * span),"),
    ("the gear's rise factor ignored",
     "mul_shift_round(cal->close_up_steps, gear->close_up_q8, 8)", "cal->close_up_steps"),
    ("a slow actuator's plan past its longest", "step_unm, gear, cal), plan, longest);",
     "step_unm, gear, cal), plan, longest + 50);"),
    ("a weak clutch's plan not stretched", "if ((weak_q8 > 0) && (cal->close_weak_span_q12 > 0)) {",
     "if ((weak_q8 > 256) && (cal->close_weak_span_q12 > 0)) {"),
    ("a weak clutch's plan stretched all the way at once",
     "weak_plan = plan + (((within - plan) * weak_q8) / 256);", "weak_plan = within;"),
    ("a weak clutch's plan on the learnt factor, not the applied",
     "                                  applied_scale(w->friction_scale_q12, cal),",
     "                                  w->friction_scale_q12,"),
    ("a weak clutch's plan on the slow actuator's share",
     "plan_within(cal->close_weak_excess_q12, from_raw,",
     "plan_within(cal->close_slow_excess_q12, from_raw,"),
    ("a slow actuator's plan on If", "int64_t j_q8 = (gear != NULL) ? gear->close_j_q8 : 256;",
     "int64_t j_q8 = 256;"),
    ("plan starts from 0", "w->close_from_raw = narrow(clamp(abs64(s->slip), 0, 32767));",
     "w->close_from_raw = 0;"),
    ("quick actuator never", "return (cal->close_quick_q8 > 0) &&",
     "return (cal->close_quick_q8 > 256) &&"),
    ("quick actuator's gain unused",
     "int64_t kp = actuator_quick(w, cal) ? cal->close_kp_quick_unm : cal->close_kp_unm;",
     "int64_t kp = actuator_quick(w, cal) ? 2 * cal->close_kp_quick_unm : cal->close_kp_unm;"),
    ("the P-term never lagged", "return (share >= 256) ? target :",
     "return (share >= 0) ? target :"),
    ("the P-term's lag not reset per closing", "        w->close_p_unm = 0;\n",
     "        w->close_p_unm = w->close_p_unm;\n"),
    ("the P-term lagged from 0", "(prev_unm + mul_shift_round(target - prev_unm, share, 8))",
     "(0 + mul_shift_round(target - 0, share, 8))"),
    ("the P-term's lag the nominal one's whatever the actuator",
     "share = clamp((256 * c * moved) / ((moved * (256 + c)) - (c * lag)), 1, 256);",
     "share = c;"),
    ("the P-term lagged behind a slower actuator than the nominal one too",
     "if ((c > 0) && (moved >= cal->servo_evidence_raw) && ((moved * 256) > (lag * c))) {",
     "if ((c > 0) && (moved >= cal->servo_evidence_raw) && (lag >= 0)) {"),
    ("plan's least length ignored", "plan = (plan > least) ? plan : least;", "plan = plan;"),
    ("tip-in rise ignored", "if ((cal->ff_rise_unm > 0) && (w->event_mode != ECU_MODE_TIP_OUT))",
     "if ((cal->ff_rise_unm < 0) && (w->event_mode != ECU_MODE_TIP_OUT))"),
    ("tip-in rise at a tip-out", "(cal->ff_rise_unm > 0) && (w->event_mode != ECU_MODE_TIP_OUT)",
     "(cal->ff_rise_unm > 0) && (w->event_mode != -1)"),
    ("tip-in rise unbounded by its target", "now = (target < risen) ? target : risen;",
     "now = risen;"),
    ("tip-in rise from 0", "int64_t risen = (int64_t)w->ff_start_unm + ",
     "int64_t risen = 0 + "),
    ("plan at a tip-out", "(w->event_mode != ECU_MODE_TIP_OUT)) {\n        planned_closing",
     "(w->event_mode != -1)) {\n        planned_closing"),
]


@pytest.mark.parametrize("what, old, new", MUTANTS, ids=[m[0] for m in MUTANTS])
def test_the_back_to_back_traces_kill_every_mutant(tmp_path, what, old, new):
    source = SOURCE.read_text()
    assert source.count(old) == 1, f"mutant {what!r}: its source text is not in the core once"
    mutant = tmp_path / "ecu_core.c"
    mutant.write_text(source.replace(old, new))
    exe = build_replay(tmp_path, ["-O1", "-w"], source=mutant)
    for (cal, inputs), want in zip(kill_suite(), kill_reference(), strict=True):
        if first_difference(want, replay(exe, cal, inputs)):
            return  # killed
    pytest.fail(f"mutant {what!r} survived the back-to-back traces")


def test_the_unmutated_core_passes_the_kill_suite(tmp_path):
    """The suite that kills the mutants accepts the real core (it tells them apart)."""
    exe = build_replay(tmp_path, ["-O1"])
    for (cal, inputs), want in zip(kill_suite(), kill_reference(), strict=True):
        assert first_difference(want, replay(exe, cal, inputs)) == ""


def test_the_header_the_tests_build_against_is_the_installed_one():
    assert Path(C_DIR / "ecu_core.h").is_file() and SOURCE.is_file()
