"""A tip-in's planned closing (:mod:`ecu.closing_constants` says why each constant): the slip
planned from its value entering the re-engagement to 0 by the relock target, and the torque
that follows the plan.

The torque above the locked one that closes the slip at a rate r is J r, J = If Jc / (If + Jc)
(Jc the car's side through the gear's ratio): the excess slows the engine and speeds up the
car. Constant, it is the least excess that closes the slip in time (the hump's floor,
``hil/studies/hump_floor.py``)."""

from __future__ import annotations

from ecu.calibration import Calibration, GearCal
from ecu.fixed import clamp, mul_shift_round
from ecu.limits import TC_MAX_UNM

__all__ = ["actuator_quick", "actuator_slow", "behind_torque_unm", "closing_plan",
           "offset_share_q8", "plan_steps_for", "planned_excess_unm", "quick_lag_q8",
           "rise_steps", "slow_share_q8"]


def rise_steps(gear: GearCal | None, cal: Calibration) -> int:
    """The planned rate's rise (periods): ``close_up_steps`` times the gear's
    :attr:`GearCal.close_up_q8` (``ecu.gear_choices`` says why 1st gear's is shorter)."""
    if gear is None:
        return cal.close_up_steps
    return mul_shift_round(cal.close_up_steps, gear.close_up_q8, 8)


def closing_plan(steps: int, from_raw: int, plan_steps: int, cal: Calibration,
                 gear: GearCal | None = None) -> tuple[int, int]:
    """The planned slip magnitude (slip LSB) ``steps`` into the re-engagement and its planned
    fall (slip LSB per period, Q8): from ``from_raw`` at the entry to 0 after ``plan_steps``,
    at a constant rate but for its rise over :func:`rise_steps` and its fall to 0 over
    ``close_land_steps``. The clutch torque above the locked one that closes the slip at a
    rate r is J*r (:func:`planned_excess_unm`), the hump: constant, it is the least that
    closes the slip in time."""
    n = clamp(plan_steps, 1, 1 << 20)
    land = clamp(cal.close_land_steps, 0, n)
    up = clamp(rise_steps(gear, cal), 0, n - land)
    start = clamp(from_raw, 0, 32767)
    rate_q8 = start * 512 // (2 * n - land - up)  # the area under the rate is the slip
    if steps >= n or steps < 0:
        return 0, 0
    if steps < up:
        return clamp(start - (rate_q8 * steps * steps // (2 * up) >> 8), 0, start), \
            rate_q8 * steps // up
    if steps <= n - land:
        return clamp(start - (rate_q8 * (2 * steps - up) // 2 >> 8), 0, start), rate_q8
    left = n - steps
    return clamp(rate_q8 * left * left // (2 * land) >> 8, 0, start), rate_q8 * left // land


def actuator_quick(moved_raw: int, lag_raw: int, cal: Calibration) -> bool:
    """Whether the actuator is known (``servo_evidence_raw`` moved) to follow more than
    ``close_quick_q8`` of its error per period (the response sums:
    :func:`ecu.controller.actuator_response`): :attr:`Calibration.close_kp_quick_unm` is
    then the planned closing's P-gain (:func:`behind_torque_unm`)."""
    return (cal.close_quick_q8 > 0 and moved_raw >= cal.servo_evidence_raw
            and moved_raw * 256 > lag_raw * cal.close_quick_q8)


def actuator_slow(moved_raw: int, lag_raw: int, cal: Calibration) -> bool:
    """Whether the actuator is known (``servo_evidence_raw`` moved) to follow less than
    ``close_slow_q8`` of its error per period (the response sums:
    :func:`ecu.controller.actuator_response`): its lag and delay add up to more than 40 ms,
    and a closing behind it takes the longer plan (:func:`plan_steps_for`). Its own gate, not
    the servo's: behind 10 ms of delay a 35-45 ms actuator's servo comes and goes (it rings
    with it on), and the plan must not."""
    return (cal.close_slow_q8 > 0 and moved_raw >= cal.servo_evidence_raw
            and moved_raw * 256 < lag_raw * cal.close_slow_q8)


def slow_share_q8(moved_raw: int, lag_raw: int, cal: Calibration) -> int:
    """How much of the slow actuator's longer plan a closing takes (Q8): all of it behind a
    slow one (:func:`actuator_slow`), none behind one known to follow ``close_slow_from_q8``
    of its error per period or more, graded in between (the nominal 20 ms actuator follows
    0.39, behind 10 ms of delay 0.30): an actuator near the gate never switches the plan."""
    if actuator_slow(moved_raw, lag_raw, cal):
        return 256
    span = cal.close_slow_from_q8 - cal.close_slow_q8
    if cal.close_slow_q8 <= 0 or span <= 0 or moved_raw < cal.servo_evidence_raw \
            or lag_raw <= 0:
        return 0
    return clamp((lag_raw * cal.close_slow_from_q8 - moved_raw * 256) * 256 // (lag_raw * span),
                 0, 256)


def plan_steps_for(entry_steps: int, moved_raw: int, lag_raw: int, friction_q12: int,
                   from_raw: int, step_unm: int, gear: GearCal | None, cal: Calibration) -> int:
    """The plan's length (periods from the re-engagement), the event ``entry_steps`` in: to
    ``close_plan_steps`` after the event, or longer, to ``close_plan_slow_steps`` at most:

    * behind a slow actuator (:func:`actuator_slow` on the response sums ``moved_raw``,
      ``lag_raw``), long enough that the planned excess is at most ``close_slow_excess_q12``
      of the engine torque's step ``step_unm`` (uNm); part of the way behind one between
      the nominal and a slow one (:func:`slow_share_q8`). Behind it the torque follows the
      plan late and the P-term makes up for it late, so the excess overshoots its plan
      (T130 in 1st gear behind 0.1 s: 5.5 % against 4.8 % nominal): a smaller excess
      overshoots less;
    * on a clutch found weak (the applied factor ``friction_q12``, mu_c / mu, above 1), by
      its share of ``close_weak_span_q12`` (all of it past 1 + span) of the way to a plan
      whose excess is ``close_weak_excess_q12`` of the step. A weak clutch slips more
      before the learner has it, so the plan starts from more slip, and the clutch torque
      rises further into it (T50 in 1st gear, mu - 15 %: 6.5 % against 4.6 %). Graded, not
      gated: the plan never jumps while the factor settles.

    A perturbed case may relock by 2.5 s."""
    least = rise_steps(gear, cal) + cal.close_land_steps
    plan = max(cal.close_plan_steps - entry_steps, least)
    longest = cal.close_plan_slow_steps - entry_steps
    if step_unm <= 0 or longest <= plan:
        return plan
    weak_q8 = 0
    if cal.close_weak_span_q12 > 0:
        weak_q8 = clamp((friction_q12 - 4096) * 256 // cal.close_weak_span_q12, 0, 256)
    slow = _part_way(plan, longest, slow_share_q8(moved_raw, lag_raw, cal),
                     cal.close_slow_excess_q12, from_raw, step_unm, gear, cal)
    weak = _part_way(plan, longest, weak_q8, cal.close_weak_excess_q12, from_raw, step_unm,
                     gear, cal)
    return clamp(max(slow, weak), plan, longest)


def _part_way(plan: int, longest: int, part_q8: int, share_q12: int, from_raw: int,
              step_unm: int, gear: GearCal | None, cal: Calibration) -> int:
    """``part_q8`` of the way from ``plan`` to the plan within ``share_q12`` of the step
    (:func:`_plan_within`, ``longest`` at most)."""
    if part_q8 <= 0:
        return plan
    within = clamp(_plan_within(share_q12, from_raw, step_unm, gear, cal), plan, longest)
    return plan + (within - plan) * part_q8 // 256


def _plan_within(share_q12: int, from_raw: int, step_unm: int, gear: GearCal | None,
                 cal: Calibration) -> int:
    """The plan (periods) whose constant rate's excess is ``share_q12`` of the step: the
    area under the rate is the slip (0 with no share: no stretch; the longest with no rate)."""
    if share_q12 <= 0:
        return 0
    cap_unm = mul_shift_round(clamp(step_unm, 0, 1 << 31), share_q12, 12)
    j_q8 = gear.close_j_q8 if gear is not None else 256
    rate_cap_q8 = cap_unm * 65536 // max(1, cal.friction_if_unm * j_q8)  # the excess's inverse
    if rate_cap_q8 <= 0:
        return 1 << 20
    least = rise_steps(gear, cal) + cal.close_land_steps
    return (clamp(from_raw, 0, 32767) * 512 // rate_cap_q8 + least + 1) // 2


def behind_torque_unm(prev_unm: int, behind_raw: int, moved_raw: int, lag_raw: int,
                      cal: Calibration) -> int:
    """The torque (uNm) on how far the slip is behind the plan (``behind_raw``, slip LSB):
    ``close_kp_unm`` per LSB (``close_kp_quick_unm`` behind a quick actuator:
    :func:`actuator_quick`), behind an actuator that follows more of its
    error per period than ``close_quick_lag_q8`` (the response sums ``moved_raw``,
    ``lag_raw``) through a first-order lag from last period's ``prev_unm``: the lag that,
    added to the actuator's, makes the nominal actuator's response (:func:`quick_lag_q8`).
    The nominal actuator's lag keeps the driveline's mode out of the loop; without it a quick
    one rang it at the same gain (S1 behind 2 ms: a 23 % first peak), and a lower gain let
    the slip lag the plan, so it humped more (4.9 % against 4.2 %)."""
    kp = cal.close_kp_quick_unm if actuator_quick(moved_raw, lag_raw, cal) else cal.close_kp_unm
    target = clamp(behind_raw * kp, -TC_MAX_UNM, TC_MAX_UNM)
    share_q8 = quick_lag_q8(moved_raw, lag_raw, cal)
    if share_q8 >= 256:
        return target
    return prev_unm + mul_shift_round(target - prev_unm, share_q8, 8)


def quick_lag_q8(moved_raw: int, lag_raw: int, cal: Calibration) -> int:
    """The P-term's lag behind an actuator quicker than the nominal one, as the share of the
    way it goes per period (Q8; 256: none). An actuator known (``servo_evidence_raw``
    moved) to follow a share r of its error per period (the response sums) lags about
    T (1/r - 1); the ECU's lag adds up with it to the nominal actuator's,
    ``close_quick_lag_q8`` = c: its share a has
    1/a = 1/c + 1 - 1/r. None for an actuator as slow as that or slower (r <= c): graded
    with r, so an actuator at a gate never switches the loop's dynamics."""
    c = cal.close_quick_lag_q8
    if c <= 0 or moved_raw < cal.servo_evidence_raw or moved_raw * 256 <= lag_raw * c:
        return 256
    return clamp(256 * c * moved_raw // (moved_raw * (256 + c) - c * lag_raw), 1, 256)


def planned_excess_unm(rate_q8: int, gear: GearCal | None, cal: Calibration) -> int:
    """The torque above the locked one (uNm) that closes the slip at ``rate_q8`` (slip LSB
    per period, Q8): ``friction_if_unm`` (If) times the rate times the gear's
    :attr:`GearCal.close_j_q8` (J / If; If alone without a gear). With If alone 1st gear's
    slip ran ahead of its plan (J is 16 % below If there) and the plan's P-term pulled back
    late, so the excess fell through the closing and the hump came early."""
    excess = mul_shift_round(rate_q8, cal.friction_if_unm, 8)
    return mul_shift_round(excess, gear.close_j_q8, 8) if gear is not None else excess


def offset_share_q8(gear: GearCal | None, planned_raw: int, past_steps: int,
                    cal: Calibration) -> int:
    """The re-engagement offset's share (Q8) a planned closing takes: the gear's
    :attr:`GearCal.close_du_q8` while the plan runs (``planned_raw`` above 0), rising to all
    of it over ``close_du_slew_steps`` once ``past_steps`` past the plan (at once with 0);
    all of it without a gear."""
    if gear is None:
        return 256
    if planned_raw != 0:
        return gear.close_du_q8
    n = cal.close_du_slew_steps
    if n <= 0:
        return 256
    past = clamp(past_steps, 0, n)  # the blend below never divides a negative: C's division
    return (gear.close_du_q8 * (n - past) + 256 * past) // n
