"""A core state settled in a mode: histories full of one value, every input valid so far (the
start of a step-by-step test that needs no run to reach it)."""

from ecu.calibration import Calibration
from ecu.core import EcuState, initial_state


def settled(cal: Calibration, mode: int, pedal_raw: int, torque_cnm: int,
            wheel_sum_raw: int = 8000, **fields: object) -> EcuState:
    """``mode`` with the pedal at ``pedal_raw``, the engine torque history at ``torque_cnm``
    (cN m) and the wheel-speed sums at ``wheel_sum_raw``; ``fields`` set the rest."""
    fresh = initial_state(cal)
    return fresh._replace(mode=mode, filled=1000, good_count=1000,
                          wheel_hist=(wheel_sum_raw,) * len(fresh.wheel_hist),
                          pedal_hist=(pedal_raw,) * len(fresh.pedal_hist),
                          torque_hist=(torque_cnm,) * len(fresh.torque_hist), **fields)
