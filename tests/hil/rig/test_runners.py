"""One entry point for every mode: ``hil.rig.run(spec)`` gives a RunResult whatever the
runner, and a spec a runner cannot honour is refused with one line."""

import numpy as np
import pytest

from ecu.calibration import calibrate
from hil.rig import RigError, run
from hil.rig.mil import run as run_mil_trace
from hil.spec import BusSpec, RunSpec
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

CAL = calibrate(vehicle_data(default_params()))
SHORT = load_scenario("tip-in").with_overrides(duration_s=1.2)


def test_mil_through_the_one_entry_point_is_the_in_process_loop():
    res = run(RunSpec(SHORT, CAL, mode="mil"))
    assert res.mode == "mil" and not res.on_bus and res.frames == {}
    direct = run_mil_trace(SHORT, CAL)
    assert np.array_equal(res.trace["accel_m_s2"], direct["accel_m_s2"])


def test_lockstep_through_the_one_entry_point_is_bit_identical_to_mil():
    spec = RunSpec(SHORT, CAL, mode="lockstep", bus=BusSpec("virtual"))
    res = run(spec)
    assert res.on_bus and res.frames["CLUTCH_REQ"] > 0
    mil = run(RunSpec(SHORT, CAL, mode="mil"))
    assert np.array_equal(res.trace["accel_m_s2"], mil.trace["accel_m_s2"])


@pytest.mark.parametrize("extra", [{"logs": ("x.blf",)}, {"bus": BusSpec("virtual")},
                                   {"faults": ("EMS_1:drop",)}])
def test_mil_refuses_what_only_a_bus_can_do(extra):
    with pytest.raises(RigError, match="--mil has no bus"):
        run(RunSpec(SHORT, CAL, mode="mil", **extra))


def test_a_run_whose_ecu_stopped_early_says_so():
    """An ECU that stops stepping well before the plant's last period (an end of run the
    plant did not send, or a quiet exit) makes the run an error with its cause named."""
    res = run(RunSpec(SHORT, CAL, mode="lockstep", bus=BusSpec("virtual")))
    assert res.early_end() is None  # it stepped through
    assert res.plant["periods"] == res.ecu["steps"]
    stopped = type(res)(**{**vars(res), "ecu": {**res.ecu, "steps": 20}})
    assert "ECU stopped after 20 of the plant's" in stopped.early_end()
