"""What the ECU remembers between two task periods, and its value at power-up."""

from __future__ import annotations

from typing import NamedTuple

from ecu.calibration import Calibration
from ecu.modes import IDLE, INIT

__all__ = ["EcuState", "history_lengths", "initial_state"]


class EcuState(NamedTuple):
    """Everything the ECU remembers between steps. State and outputs are named tuples (as
    immutable as a frozen dataclass, and built several times faster: the core runs once per
    period on every rig); the inputs stay a dataclass, for ``dataclasses.replace`` in tests."""

    mode: int
    steps: int  # since the event (control) or since entering the mode
    wheel_hist: tuple[int, ...]  # wheel-speed sums, newest last
    pedal_hist: tuple[int, ...]  # pedal raw, newest last
    debounce: int
    gain: int
    integ: int  # integrator (uNm, or 1e-5 rad/s for the "after" form)
    tc_unm: int  # torque capacity commanded
    reengage_du: int  # re-engagement: extra desired acceleration, mrad/s^2
    clamp_raw: int  # clamp-force request
    lock_count: int
    ramping: bool  # re-engagement: clutch locked, clamp ramping to full
    good_count: int  # consecutive good input cycles (fault recovery)
    filled: int  # history samples collected since start
    tf_prev_cnm: int = 0  # engine torque one step ago (tip-out feed-forward)
    event_mode: int = IDLE  # the event being handled (its gain program runs on in REENGAGE)
    event_steps: int = 0  # steps since that event
    feedforward: bool = False  # tip-out: capacity still follows the falling engine torque
    torque_hist: tuple[int, ...] = ()  # engine torque (cN m) over the event window, newest last
    implausible: int = 0  # pedal events the engine torque did not follow (saturating)
    ff_start_unm: int = 0  # feed-forward law: the clutch torque its ramp starts from
    clamp_seen_raw: int = -1  # ClampForceActual last period of an event (0.1 N; -1: none)
    clamp_sent_raw: int = 0  # the clamp request sent last period (0.1 N)
    clamp_moved_raw: int = 0  # the actuator's response sums (controller.actuator_response)
    clamp_lag_raw: int = 0
    slip_prev_raw: int = 0  # the slip last period (0.25 rpm): how fast it closes
    speed_prev_raw: int = -1  # EngineSpeed last period (0.25 rpm; -1: invalid)
    friction_scale_q12: int = 4096  # mu_c / the friction learnt (ecu.friction), Q12
    event_tf_cnm: int = 0  # engine torque before the event (the torque window's oldest)
    event_slipped: bool = False  # the clutch slipped in this event (ecu.friction.hedged)
    close_from_raw: int = 0  # the slip's magnitude entering REENGAGE (0.25 rpm): the plan's start
    close_p_unm: int = 0  # the plan's P-term last period (1e-6 N m): planned_closing's lag


def history_lengths(cal: Calibration) -> tuple[int, int, int]:
    """Samples kept of the wheel-speed sum, the pedal and the engine torque."""
    wheel = cal.accel_window_steps + cal.pedal_window_steps + cal.debounce_steps + 1
    return wheel, cal.pedal_window_steps + 1, cal.pedal_window_steps + cal.debounce_steps + 1


def initial_state(cal: Calibration) -> EcuState:
    """Power-up: INIT at full clamp until the histories are filled with valid inputs."""
    nw, np_, nt = history_lengths(cal)
    return EcuState(mode=INIT, steps=0, wheel_hist=(0,) * nw, pedal_hist=(0,) * np_,
                    debounce=0, gain=0, integ=0, tc_unm=0, reengage_du=0,
                    clamp_raw=cal.clamp_max_raw, lock_count=0, ramping=False, good_count=0,
                    filled=0, torque_hist=(0,) * nt)
