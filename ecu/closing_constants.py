"""A tip-in's rise and planned closing's constants (:func:`ecu.controller.closing_plan`), each
with its reason (read by :func:`ecu.calibration.calibrate` for the feed-forward law).

A tip-in's slip holds If x slip of the flywheel's momentum, and the clutch spends it as torque
above the locked one, If x the closing rate: that excess is the re-engagement hump. The
least hump that still relocks in time closes at a constant rate from the first peak's end to
the relock target, so the plan does that, with a soft start and landing."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

__all__ = ["closing_constants"]


def closing_constants(steps: Callable[[float], int], period_s: float) -> dict[str, Any]:
    """The plan's constants (``steps``: seconds to task periods) at the task period
    ``period_s``."""
    return dict(
        # the feed-forward rises at most 1350 N m/s, faster than any engine torque in the
        # matrix (T130: 1200 N m/s), so the clutch keeps up with the engine and the slip stops
        # growing once it carries the desired acceleration's torque, as the closing oracle's
        # does (bench/bench_closing_oracle.py); the 75 ms ramp still times the I-law. The ramp
        # alone (0.075 s): 100 matrix misses, 900 N m/s: 105, 1350 N m/s and up: 87
        ff_rise_unm=int(round(1350e6 * period_s)),
        # the slip is planned to 0 at 1.5 s after the ECU detects the event, the nominal
        # relock target: the landing brings it into the lock band early, and the relock is
        # timed from the pedal, so nominal tip-ins relock at 1.37-1.48 s (1.40 s: 136 matrix
        # misses, 1.45 s: 109, 1.48 s: 98; docs/ecu.md)
        close_plan_steps=steps(1.50),
        # a tip-in's control ends at 0.2 s, when its first peak is over (S1's at 0.25 s after
        # the pedal, 0.2 s after its detection); 0.25-0.3 s humped more (docs/ecu.md)
        close_start_steps=steps(0.20),
        # the planned rate rises over 0.23 s (hil tune; 1st gear's over 0.08 s: ecu.gear_choices
        # says why; above it a short rise humps a strong clutch or heavy car over 5 %)
        close_up_steps=steps(0.23),
        # ... and falls to 0 over the last 0.15 s: the excess torque ends without a jerk
        # (0.08 s: 7 jerk misses, 0.25 s: a larger hump; the matrix)
        close_land_steps=steps(0.15),
        # past the plan the re-engagement offset's share rises to all of it over the landing's
        # 0.15 s, not at once: at once it stepped 1st gear's torque 0.47 N m under a slip
        # still open (T50 in 1st gear, gross: hump 5.04 -> 4.89 %; the matrix 58 -> 57
        # misses, the same over 0.1 s or 0.3 s)
        close_du_slew_steps=steps(0.15),
        **_longer_plans(steps, period_s),
        # 0.81 N m per rad/s of slip behind the plan (hil tune; about 2x the micro-slip
        # term's, hand-swept): the slip follows the plan; 1x lets it lag and close
        # late. 3x met 10 more matrix targets, but
        # over the car's tolerances (hil montecarlo tip-in --n 10000) S1 overshot 20 % in
        # 3.6 % of the runs, a 5-10 ms or a 35-50 ms actuator behind 8-10 ms of delay ringing
        # the driveline; 2x: 0.03 % (docs/ecu.md)
        close_kp_unm=21_306,
        # ... and 0.81 behind an actuator known to follow more than 0.47 of its error
        # per 10 ms period (a 2 ms one moves 0.99, seen through 10 ms of delay 0.55; the
        # nominal 20 ms one 0.39, behind a 10 ms delay 0.30), the gate scaling with T: an
        # actuator moves about T / (tau + delay) of its error per period T
        close_kp_quick_unm=21_306, close_quick_q8=max(1, int(round(120 * period_s / 0.010))),
        # behind an actuator that follows more of its error per period than the nominal 20 ms
        # one (1 - exp(-T / 20 ms) = 0.39), the P-term goes through the lag that adds up with
        # the actuator's to the nominal one's: unlagged the gain rings the driveline there
        # (S2 in 1st gear behind 2 ms and 10 ms of delay: a 42 % first peak; S1 behind 2 ms:
        # 23 %), and half the gain let the slip lag the plan (S1 behind 2-10 ms: humps of
        # 4.9 % against 4.2 % behind 20 ms). Graded with the actuator's response: lagged
        # only behind a quick one, a 7-9 ms actuator behind 10 ms of delay at the gate rang
        # (hil montecarlo: 10 runs over 20 %) (docs/ecu.md)
        close_quick_lag_q8=int(round(256 * (1.0 - math.exp(-period_s / 0.020)))),
        # the ramp to the idle clamp waits for the slip within 0.5 rpm of 0 (2 LSB: each
        # speed's quantisation), or for 0.15 s inside the 5 rpm lock band (a speed sensor's
        # offset; the slip closes 0.5 rad/s in that time at the slowest nominal rate): the
        # ramp's first periods closed the last 0.3 rad/s at once, a jolt at lock-up (T50 in
        # 3rd gear: hump 5.15 -> 4.06 %; the matrix: 87 -> 74 misses; docs/ecu.md)
        lock_exact_raw=2, lock_settle_steps=steps(0.15),
    )


def _longer_plans(steps: Callable[[float], int], period_s: float) -> dict[str, Any]:
    """When a tip-in's plan runs past the nominal relock target: behind a slow actuator, on a
    clutch found weak (:func:`ecu.planned_closing.plan_steps_for`)."""
    return dict(
        # behind a slow actuator (its lag and delay add up to more than 40 ms: one moving less
        # than T / 40 ms of its error per period T) the plan is long enough that its excess
        # is at most 1.75 % of the engine torque's step, to 2.4 s after the event at most
        # (0.1 s inside a perturbed case's relock limit): the torque follows the plan late
        # there and the P-term's late push overshoots it (T130 in 1st gear behind 0.1 s: a
        # 5.5 % hump against 4.8 % nominal; 2.7 % so). The matrix: 57 -> 38 misses; 1.5 % and
        # 2.25 % the same, 2.5 % 41; to 2.2 s or 2.3 s at most 40. The servo's gate (50 ms)
        # left 35-45 ms actuators out (T50: 6.1 % behind 40 ms), and behind 10 ms of delay
        # the servo comes and goes there; 27-32 ms (the matrix: 34-36 misses) is too near
        # the nominal 20 ms actuator's 0.39 of its error per period (docs/ecu.md)
        close_slow_excess_q12=int(round(0.0175 * 4096)), close_plan_slow_steps=steps(2.40),
        close_slow_q8=max(1, int(round(256 * period_s / 0.040))),
        # ... and part of the way behind one between it and T / 29 ms (the nominal 20 ms
        # actuator follows 0.39 of its error per period, behind 5 ms of delay 0.33, 10 ms
        # 0.30): graded, not gated, so a rig whose delay varies never switches the plan. T50
        # in 1st gear behind 10 ms of delay: hump 5.17 -> 4.58 %, relock 1.45 -> 1.73 s; the
        # matrix 31 -> 30 misses; over the car's tolerances P(hump > 5 %) 0.020 -> 0.010, none
        # of the cars whose lag and delay add up to 30-40 ms (19 % of them at 0.93-1.0 of the
        # friction before). From T / 28 ms or T / 26 ms: 31 (relocks past 1.8 s, measured
        # against a_final)
        close_slow_from_q8=max(1, int(round(256 * period_s / 0.029))),
        # on a clutch found weak (the applied factor mu_c / mu above 1, past the learner's
        # 2 % deadband), graded: all of the way, 0.10 above 1 (mu 11 % low), to a plan whose
        # excess is 2.25 % of the step. It slips more before the learner has its friction
        # (0.2 s), so the plan starts from more slip (T50 in 1st gear, mu - 15 %: 14 against
        # 11 rad/s) and the clutch torque rises further into it: a 6.5 % hump against 4.6 %,
        # and 5.2 % is the least that still relocks by 1.5 s. The matrix: 38 -> 33 misses,
        # every mu - 15 % hump; 2 % or a span of 0.075 or 0.15 the same. Over the car's
        # tolerances (hil montecarlo tip-in --n 10000) the hump exceeds 5 % in 6.6 % of the
        # runs against 15.9 % (a span of 0.15: 8.2 %, 0.075: 5.9 %; docs/ecu.md)
        close_weak_excess_q12=int(round(0.0225 * 4096)),
        close_weak_span_q12=int(round(0.10 * 4096)),
    )
