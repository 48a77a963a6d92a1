"""Mode detection from the accelerator pedal: tip-in, tip-in with backlash, tip-out.

An event is a pedal rate beyond ``pedal_rate_threshold_raw`` LSBs per ``pedal_window_steps``
for ``debounce_steps`` consecutive steps: the window averages the 0.4 % pedal quantisation, the
debounce rejects a single noisy sample, and a slow press never reaches the rate. Whether a
tip-in crosses the backlash is decided from the acceleration *before* the pedal moved (paper
§3.4.1): positive -> the driveline is loaded on its drive flank; zero or negative -> backlash.

Modes are the DBC's ``EcuMode`` values.
"""

from __future__ import annotations

from ecu.calibration import Calibration

__all__ = ["FAULT", "IDLE", "INIT", "REENGAGE", "TIP_IN", "TIP_IN_BACKLASH", "TIP_OUT",
           "classify_event", "torque_follows", "update_debounce"]

INIT = 0
IDLE = 1
TIP_IN = 2
TIP_IN_BACKLASH = 3
TIP_OUT = 4
REENGAGE = 5
FAULT = 6


def update_debounce(count: int, pedal_delta_raw: int, cal: Calibration) -> int:
    """Signed run length: +n after n steps of fast rise, -n after n steps of fast fall."""
    th = cal.pedal_rate_threshold_raw
    if pedal_delta_raw >= th:
        return count + 1 if count > 0 else 1
    if pedal_delta_raw <= -th:
        return count - 1 if count < 0 else -1
    return 0


def classify_event(count: int, pre_event_accel: int, cal: Calibration) -> int:
    """The event the debounce count signals (or IDLE for none)."""
    if count >= cal.debounce_steps:
        return TIP_IN if pre_event_accel > cal.backlash_accel_threshold else TIP_IN_BACKLASH
    if count <= -(cal.tip_out_debounce_steps or cal.debounce_steps):
        return TIP_OUT
    return IDLE


def torque_follows(event: int, torque_hist: tuple[int, ...], cal: Calibration) -> bool:
    """The engine torque moved with the pedal over the event window (plausibility: a pedal
    step the torque does not follow is a faulty or forged pedal, not a tip-in)."""
    change = torque_hist[-1] - torque_hist[0]
    return change <= -cal.torque_follow_cnm if event == TIP_OUT else \
        change >= cal.torque_follow_cnm
