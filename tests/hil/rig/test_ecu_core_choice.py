"""``--ecu-core c`` runs the C twin of the ECU core wherever the Python core runs: in the
in-process loop and in the ECU node over the real bus (software in the loop). Both cores give
the same run bit for bit: the same raw clamp request on every period, the same trace."""

import os
import subprocess
import sys

import numpy as np
import pytest

from ecu import ccore
from ecu.calibration import calibrate
from ecu.cores import ENV_VAR
from hil.rig import run
from hil.spec import RunSpec
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

pytestmark = pytest.mark.skipif(not ccore.available(), reason=ccore.unavailable_reason())
VEHICLE = vehicle_data(default_params())
SHORT = load_scenario("tip-in").with_overrides(duration_s=1.5)


@pytest.mark.parametrize("law", ["paper", "feedforward"])
def test_the_in_process_loop_with_the_c_core_is_bit_identical(monkeypatch, law):
    cal = calibrate(VEHICLE, law=law)
    monkeypatch.setenv(ENV_VAR, "python")
    py = run(RunSpec(SHORT, cal, mode="mil"))
    monkeypatch.setenv(ENV_VAR, "c")
    c = run(RunSpec(SHORT, cal, mode="mil"))
    assert (py.ecu_core, c.ecu_core) == ("python", "c")
    assert set(c.trace.series) == set(py.trace.series)
    for name, values in py.trace.series.items():
        assert np.array_equal(values, c.trace[name]), name


@pytest.mark.slow
def test_the_c_ecu_node_on_the_bus_reproduces_the_python_node_period_for_period(monkeypatch):
    """Lock-step over the loopback broker, plant and ECU as processes (the node started as
    ``python -m ecu --lockstep``, its core from the inherited ANTISHUFFLE_ECU_CORE)."""
    cal = calibrate(VEHICLE, law="feedforward")
    results = {}
    for core in ("python", "c"):
        monkeypatch.setenv(ENV_VAR, core)
        results[core] = run(RunSpec(SHORT, cal, mode="lockstep"))
    py, c = results["python"], results["c"]
    assert (py.ecu_core, c.ecu_core) == ("python", "c")  # each node says which core stepped
    assert c.ecu["requests_raw"] == py.ecu["requests_raw"]
    assert min(py.ecu["requests_raw"]) < cal.clamp_max_raw  # the event was handled
    assert np.array_equal(c.trace["accel_m_s2"], py.trace["accel_m_s2"])


def test_an_unknown_core_is_one_line_and_exit_2():
    done = subprocess.run([sys.executable, "-m", "hil", "run", "tip-in", "--mil",
                           "--param", "duration_s=1"], capture_output=True, text=True,
                          env={**os.environ, ENV_VAR: "fortran"})
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1] == \
        f"hil: error: {ENV_VAR}=fortran: expected python or c"
