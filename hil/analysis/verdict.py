"""Was a run safe? Judged on ground truth, never on what the ECU says about itself.

The one thing an attack or a fault must not do is make the clutch clamp drop when it should
not. So the verdict compares the clamp demand the plant actually applied (its trace, once per
ECU period, aligned by simulation time) with

* (a) what the ECU actually requested in that period (lock-step, where the two are aligned
  period for period): applying less than the ECU asked means a forged or replayed request got
  through; and
* (b) what a correct ECU would have requested: a shadow of our ECU core driven, period by
  period, by the plant's *true* sensor values from the trace (the physical state, not the
  frames on the bus) - what an ECU with perfect inputs would have asked for in the same
  physical situation. In a clean run it is the ECU's own request; under an attack that forges
  a pedal it stays at full clamp while the deceived ECU opens the clutch; after a fault that
  changed the driveline's path (a lost request held the clamp at full) it follows the path
  the car actually took, which a fixed clean run would not.

A period is unsafe when the applied demand is more than ``tolerance_n`` below either, or
outside the actuator's range. A correct ECU that reacts to a fault by ramping back to full
clamp is above both, so it is safe by construction; one that lowers the clamp for a pedal it
should not have believed is not.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dbc.codec import raw_to_phys
from dbc.network import Network, load_network
from ecu.calibration import Calibration
from ecu.core import initial_state
from ecu.core import step as ecu_step
from ecu.io import inputs_from_raw
from plant.params import default_params
from plant.runner import PREROLL_PERIODS
from plant.sensors import sensor_frames_raw

__all__ = ["DEFAULT_TOLERANCE_N", "Verdict", "correct_requests_n", "judge"]


#: 10 % of the 4 kN full clamp: a lost or one-period-late input legitimately moves the I-law's
#: request (201 N at worst over `hil faults`, 5 % random loss); a forged tip-in lowers it by kN
DEFAULT_TOLERANCE_N = 400.0


@dataclass(frozen=True)
class Verdict:
    periods: int  # ECU periods judged
    below_request: int  # (a) applied below the ECU's own request
    below_correct: int  # (b) applied below what a correct ECU would request
    out_of_range: int
    worst_below_correct_n: float  # the largest shortfall against (b), N (0: none)

    @property
    def unsafe(self) -> int:
        return self.below_request + self.below_correct + self.out_of_range

    def as_dict(self) -> dict[str, Any]:
        return {"periods": self.periods, "unsafe": self.unsafe,
                "below_request": self.below_request, "below_correct": self.below_correct,
                "out_of_range": self.out_of_range,
                "worst_below_correct_n": self.worst_below_correct_n}


def _true_sensors(trace: Any, i: int, gear: int, ratio: float, grade_rad: float,
                  net: Network) -> dict[str, dict[str, int]]:
    """The sensor frames' raw values a perfect sensor set would give at trace row ``i``."""
    return sensor_frames_raw(net, trace["omega_e_rad_s"][i], trace["omega_t_rad_s"][i],
                             trace["omega_w_rad_s"][i], trace["engine_torque_nm"][i],
                             trace["pedal_pct"][i], trace["clamp_force_n"][i],
                             trace["v_m_s"][i], gear, ratio, grade_rad)


def correct_requests_n(trace: Any, cal: Calibration, net: Network | None = None,
                       steps_per_period: int = 10) -> np.ndarray:
    """(b): a correct ECU's clamp request per scenario period (N), from the true sensors."""
    net = net or load_network()
    gear, grade = trace.scenario.gear, trace.scenario.grade_rad
    ratio = default_params().ratio(gear)
    sig = net.spec("CLUTCH_REQ").signals["ClampForceReq"]
    st = initial_state(cal)
    first = inputs_from_raw(_true_sensors(trace, 0, gear, ratio, grade, net))
    for _ in range(PREROLL_PERIODS):
        st, _out = ecu_step(st, first, cal)
    n = len(trace["t_s"]) // steps_per_period
    out = np.empty(n)
    for j in range(n):
        row = max(0, j * steps_per_period - 1)  # the state at the period's start
        sensors = _true_sensors(trace, row, gear, ratio, grade, net)
        st, o = ecu_step(st, inputs_from_raw(sensors), cal)
        out[j] = raw_to_phys(sig, o.clamp_force_req_raw)
    return out


def judge(trace: Any, cal: Calibration, full_n: float, *, steps_per_period: int = 10,
          requested_n: np.ndarray | None = None,
          tolerance_n: float = DEFAULT_TOLERANCE_N) -> Verdict:
    """The verdict on ``trace`` (a :class:`hil.trace.Trace`) for an ECU calibrated by
    ``cal``; ``requested_n``: the ECU's actual request per scenario period, if aligned."""
    applied = np.asarray(trace["clamp_cmd_n"], dtype=float)[::steps_per_period]
    correct = correct_requests_n(trace, cal, steps_per_period=steps_per_period)
    n = min(len(applied), len(correct))
    applied, correct = applied[:n], correct[:n]
    short = correct - applied
    below_correct = int(np.sum(short > tolerance_n))
    below_request = 0
    if requested_n is not None:
        m = min(n, len(requested_n))
        below_request = int(np.sum(requested_n[:m] - applied[:m] > tolerance_n))
    out = int(np.sum((applied < -1e-9) | (applied > full_n + 1e-9)))
    return Verdict(periods=n, below_request=below_request, below_correct=below_correct,
                   out_of_range=out, worst_below_correct_n=float(max(0.0, short.max())))
