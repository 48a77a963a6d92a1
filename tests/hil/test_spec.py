"""A run is one frozen, serialisable description: it survives JSON unchanged, so a child
process or a remote worker runs exactly what the command line built."""

import pytest

from hil.params import build_calibration
from hil.spec import BusSpec, RunSpec
from plant.scenario import load_scenario


def test_a_run_spec_survives_json_unchanged():
    spec = RunSpec(load_scenario("tip-in-backlash").with_overrides(gear=2, duration_s=3.0),
                   build_calibration({"task_period_ms": 5.0}), "lockstep",
                   {"mu_scale": 1.1, "actuator_tau_s": 0.05},
                   BusSpec("virtual", "x"), faults=("EMS_1:drop@0.5-0.6",),
                   logs=("run.blf",), restart_ecu=True, keep_awake=False)
    assert RunSpec.from_json(spec.to_json()) == spec
    open_loop = RunSpec(load_scenario("tip-out"), None, "mil")
    assert RunSpec.from_json(open_loop.to_json()) == open_loop


def test_an_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="mode 'fast': expected one of mil, lockstep"):
        RunSpec(load_scenario("tip-in"), None, "fast")
