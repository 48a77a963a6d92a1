"""The clutch's friction learnt from the engine's side while an event runs.

The flywheel's balance If*dwe/dt = Tf - Tc holds whether the clutch slips or not, so the
engine torque and speed the ECU reads give the torque the clutch carries. While it slips that
torque *is* the capacity of the clamp the actuator reports; while it sticks it is at most
that. A clutch stronger or weaker than the calibrated mu_c (wear, temperature: +-15 % in the
benchmark) is then one factor on the clamp, ``friction_scale_q12`` = mu_c / mu_true (4096 =
as calibrated), learnt by one step per period towards the period's estimate (a share of the
way: :func:`friction_scale`): the first-peak shunt of a strong clutch came
from the 15 % more torque it carried through the control phase until the slow I-correction
took it back.

Until the clutch slips in an event the learner has no evidence from that event, and the two
ways of being wrong are not alike: too little clamp shows at once as slip, which the learner
measures and corrects in a few periods; too much shows only as a locked clutch carrying more
than planned, and that is the first peak. So until it slips the clamp assumes the friction
``friction_hedge_q12`` above the learnt one, and the learner starts from there
(:func:`hedged`).
"""

from __future__ import annotations

from ecu.calibration import Calibration
from ecu.fixed import clamp, mul_shift_round, sat_s32

__all__ = ["FRICTION_SCALE_MAX_Q12", "FRICTION_SCALE_MIN_Q12", "FRICTION_SCALE_ONE_Q12",
           "FRICTION_TORQUE_MIN_UNM",
           "applied_scale", "carried_torque", "friction_scale", "hedged", "scaled_clamp"]

FRICTION_SCALE_ONE_Q12 = 4096
#: mu_c / mu_true within 0.7 .. 1.4: a dry clutch's friction spans about that between a cold
#: new facing and a hot worn one; outside it the ECU trusts no estimate
FRICTION_SCALE_MIN_Q12 = 2867
FRICTION_SCALE_MAX_Q12 = 5734
#: the least torque (uNm) the clutch must carry to teach the factor: one LSB of the engine
#: speed's change in a period is If x 2.6 rad/s^2 = 0.45 N m, under 5 % of 10 N m
FRICTION_TORQUE_MIN_UNM = 10_000_000


def carried_torque(tf_sum_cnm: int, speed_raw: int, speed_prev_raw: int,
                   cal: Calibration) -> int:
    """The torque the clutch carried over the last period (uNm): the engine's (``tf_sum_cnm``
    is this period's and the last's, summed), less what the flywheel took, If times the
    engine speed's change."""
    dw = clamp(speed_raw, 0, 65535) - clamp(speed_prev_raw, 0, 65535)
    return sat_s32(tf_sum_cnm * 5_000 - dw * cal.friction_if_unm)


def friction_scale(scale_q12: int, carried_unm: int, clamp_raw: int, slip_prev_raw: int,
                   slip_raw: int, cal: Calibration) -> int:
    """The next factor on the clamp, from last period's carried torque ``carried_unm`` and
    measured clamp ``clamp_raw`` (0.1 N). While the clutch slipped (both slips beyond
    ``friction_slip_min_raw``, one sign, the torque along them) the torque it carried was the
    measured clamp's capacity: that clamp over the one that carries the torque at the
    calibrated mu is the period's estimate of the factor, and the factor goes
    ``friction_rate_q8`` of the way to it. While it stuck the factor may only fall to it, when
    carrying the torque would take more clamp than there was. A share of the way, not of the
    error in newtons (before: 30 % of a 1400 N clamp's error per period), learns as fast on a
    gentle tip-in's clamp as on a hard one's. No evidence below
    :data:`FRICTION_TORQUE_MIN_UNM`."""
    magnitude = carried_unm if carried_unm >= 0 else -carried_unm
    if cal.friction_rate_q8 <= 0 or clamp_raw <= 0 or magnitude < FRICTION_TORQUE_MIN_UNM:
        return scale_q12
    needed = clamp(mul_shift_round(magnitude, cal.clamp_per_unm_q32, 32), 0, 1 << 20)
    slip_mag = slip_prev_raw if slip_prev_raw >= 0 else -slip_prev_raw
    kinetic_q12 = 4096 + mul_shift_round(clamp(slip_mag, 0, 32767), cal.friction_stribeck_q16, 16)
    needed = mul_shift_round(needed, kinetic_q12, 12)
    estimate = clamp(clamp_raw * 4096 // max(needed, 1), FRICTION_SCALE_MIN_Q12,
                     FRICTION_SCALE_MAX_Q12)
    low = cal.friction_slip_min_raw
    slipping = (slip_prev_raw >= low and slip_raw >= low and carried_unm > 0) or \
        (slip_prev_raw <= -low and slip_raw <= -low and carried_unm < 0)
    stuck = -cal.lock_slip_raw <= slip_prev_raw <= cal.lock_slip_raw \
        and -cal.lock_slip_raw <= slip_raw <= cal.lock_slip_raw
    if not (slipping or (stuck and estimate < scale_q12)):
        return scale_q12
    return clamp(scale_q12 + mul_shift_round(estimate - scale_q12, cal.friction_rate_q8, 8),
                 FRICTION_SCALE_MIN_Q12, FRICTION_SCALE_MAX_Q12)


def applied_scale(scale_q12: int, cal: Calibration) -> int:
    """The learnt factor as applied (Q12): less ``friction_deadband_q12`` towards 1, so the
    estimate's noise and the Stribeck fit's error (a few 0.1 % on the nominal clutch) leave
    a calibration tuned on that clutch alone."""
    band = cal.friction_deadband_q12
    one = FRICTION_SCALE_ONE_Q12
    return scale_q12 - band if scale_q12 > one + band else \
        scale_q12 + band if scale_q12 < one - band else one


def scaled_clamp(clamp_raw: int, scale_q12: int, cal: Calibration) -> int:
    """A clamp request for the calibrated mu, for the learnt friction (as applied:
    :func:`applied_scale`)."""
    return clamp(mul_shift_round(clamp_raw, applied_scale(scale_q12, cal), 12), 0,
                 cal.clamp_max_raw)


def hedged(scale_q12: int, slipped: bool, cal: Calibration) -> int:
    """The factor an event's clamp uses: the learnt one once the clutch has slipped in it,
    before that ``friction_hedge_q12`` (Q12) of it (more friction than learnt). Without a
    learner (a rate of 0) there is nothing to hand the hedge to: none."""
    if slipped or cal.friction_rate_q8 <= 0:
        return scale_q12
    return clamp(mul_shift_round(scale_q12, cal.friction_hedge_q12, 12), FRICTION_SCALE_MIN_Q12,
                 FRICTION_SCALE_MAX_Q12)
