"""Event detection, re-engagement and fault recovery constants: the choices the paper leaves
open, each with its reason (read by :func:`ecu.calibration.calibrate`)."""

from __future__ import annotations

from collections.abc import Callable

from ecu.units import ACCEL_LSB, CLAMP_LSB_N, SLIP_LSB_RAD_S

__all__ = ["event_constants"]


def event_constants(steps: Callable[[float], int], task_period_s: float) -> dict[str, int]:
    """Event detection, re-engagement and fault recovery: the choices the paper leaves open,
    each with its reason."""
    return dict(
        pedal_window_steps=steps(0.020),  # 20 ms: the paper's 0.1 s ramp moves 10 % in it
        pedal_rate_threshold_raw=8,  # 3.2 % in 20 ms = 160 %/s: a brisk press, 8x pedal noise
        debounce_steps=2,  # two windows in a row: one noisy sample cannot start an event
        backlash_accel_threshold=50,  # 0.05 rad/s^2 = 0.016 m/s^2, above sensor noise
        control_steps=steps(0.40),  # shunt is over in < 0.3 s (paper §4.1); 0.1 s margin
        # tip-out: 70 % of the locked torque keeps the clutch slipping forward (engine ahead),
        # so the wheels get +capacity, never the negative swing that crosses the backlash
        tip_out_margin_q8=int(round(0.70 * 256)),  # Q8
        torque_settled_cnm=50,  # 0.5 Nm per step: the EMS torque has stopped ramping
        # plausibility: over the pedal window and the debounce (40 ms at 10 ms) the engine
        # torque must move >= 3 Nm with the pedal, else the pedal event is no tip-in/out: a
        # genuine 0.1 s tip-in moves it ~30 Nm there; 3 Nm is 30 LSB, far above its noise
        torque_follow_cnm=300,
        # 0.18 rad/s^2: the bump (with the estimator's bias) stays inside S1's +-5 % band
        reengage_du_max=180,
        reengage_du_min=120,  # > 2x the estimator's bias; lock-up step only 0.04 m/s^2
        reengage_slip_low_raw=int(round(2.0 / SLIP_LSB_RAD_S)),  # 2 rad/s: final approach
        reengage_du_rate=max(1, int(round(2.0 * task_period_s / ACCEL_LSB))),  # 2 rad/s^3
        lock_slip_raw=20,  # 5 rpm: 20 LSB of 0.25 rpm, well above quantisation
        lock_confirm_steps=steps(0.03),
        clamp_ramp_raw=int(round(10_000.0 * task_period_s / CLAMP_LSB_N)),  # 10 kN/s
        reengage_escalate_steps=steps(3.0),  # overdue: du rises until the clutch locks
        # 1 s of escalation later, full clamp: the bound for a calibration too weak to close
        # the slip at all (a gain near 0); no accepted calibration relocks later
        reengage_timeout_steps=steps(4.0),
        recover_steps=steps(0.10),  # 100 ms of good inputs before intervening again
    )
