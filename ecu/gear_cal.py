"""Per-gear constants of the ECU step (:class:`GearCal`, one per gear the plant has)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["GearCal"]


@dataclass(frozen=True)
class GearCal:
    """Per-gear constants."""

    gear: int
    gf_q16: int  # desired accel per engine torque: mrad/s^2 per cNm, Q16
    gt_q16: int  # desired accel per load torque (positive; subtracted): mrad/s^2 per cNm, Q16
    ifn_q8: int  # flywheel inertia torque If*n*y: uNm per mrad/s^2, Q8 (bumpless start)
    # the gains' factor in this gear, Q8: while the clutch slips, the wheels see n*Tc over
    # the same inertia in every gear, so the loop gain K*n/(Ic+It) is the same as in the
    # lowest gear (where the paper tuned its gains) with K scaled by n_lowest/n (1.0 there)
    gain_scale_q8: int = 256
    # the slip-closing integral's factor, n/n_lowest (Q8), undoing gain_scale_q8 there: the
    # slip's dynamics see the flywheel (If, the same in every gear), and an extra torque
    # dTc lifts the car's acceleration by dTc/Tc of the step in any gear, so closing the
    # slip wants the same torque, not the gear's gain
    slip_scale_q8: int = 256
    # the clutch torque per wheel acceleration while it slips, Ic/n: uNm per mrad/s^2, Q8
    jwn_q8: int = 0  # (the feed-forward law's extra torque for a raised desired acceleration)
    slip_target_q8: int = 256  # the micro-slip target's share here, Q8 (controller.slip_error)
    slip_release_q8: int = 256  # its fall's rate re-engaging, a factor on slip_release_q16, Q8
    control_cut_q8: int = 256  # the control phase's cuts here, Q8 (controller.control_steps_for)
    # a tip-out's feed-forward start and ramp rate here, factors on the law's, Q8
    tip_out_start_q8: int = 256
    tip_out_ramp_q8: int = 256
    # the re-engagement offset's share of its torque (jwn x du) in a planned closing, Q8
    close_du_q8: int = 256
    # the slip's inertia over If, Jc / (If + Jc), Jc = Ic/n^2 (Q8): an excess E above the
    # locked torque slows the engine and speeds the car, so the slip closes at E/J
    close_j_q8: int = 256
    # the planned closing's rate rise here, a factor on close_up_steps, Q8
    close_up_q8: int = 256
