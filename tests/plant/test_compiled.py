"""The compiled plant is the Python plant, compiled: same numbers, same records, same sensors.

numba is a dependency of the project, so these tests run everywhere the project installs."""

from __future__ import annotations

import numpy as np
import pytest

from ecu.calibration import calibrate
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant import compiled
from plant.params import default_params
from plant.physics import PlantModel
from plant.quasi_static import RIGID_ACCEL
from plant.record import SERIES
from plant.runner import PlantRunner
from plant.scenario import load_scenario

_STATE_SERIES = ("omega_e_rad_s", "omega_t_rad_s", "omega_w_rad_s", "v_m_s", "clamp_force_n",
                 "locked")


def _both(scenario: str, gear: int, **options: float) -> tuple[dict, dict]:
    sc = load_scenario(scenario).with_overrides(gear=gear)
    cal = calibrate(vehicle_data(default_params()))
    py = run(sc, cal, compiled=False, **options).series
    cc = run(sc, cal, compiled=True, **options).series
    return py, cc


@pytest.mark.parametrize("scenario", ["tip-in", "tip-out", "tip-in-backlash"])
@pytest.mark.parametrize("gear", [1, 3])
def test_the_compiled_plant_agrees_with_python_to_1e_12_on_every_series(scenario: str,
                                                                       gear: int) -> None:
    py, cc = _both(scenario, gear)
    for key in py:
        scale = max(float(np.max(np.abs(py[key]))), 1e-300)
        np.testing.assert_allclose(cc[key], py[key], rtol=0, atol=1e-12 * scale, err_msg=key)
    # the runs exercise what a compiler could get wrong: the clutch unlocks and locks again,
    # the shaft crosses its backlash
    slipping = py["slip_rad_s"] != 0.0
    assert slipping.any() and not slipping[-1]
    assert (py["backlash_contact"] == 0).any() or scenario == "tip-in"


def test_the_compiled_plant_agrees_with_an_actuator_lag_an_input_delay_and_a_heavy_car() -> None:
    py, cc = _both("tip-in", 2, actuator_tau_s=0.1, input_delay_s=0.005, mass_kg=2200.0,
                   tyre_stiffness_scale=0.8, mu_scale=0.85)
    for key in _STATE_SERIES + ("accel_m_s2",):
        np.testing.assert_allclose(cc[key], py[key], rtol=1e-12, atol=1e-12, err_msg=key)


def test_a_runner_reports_the_same_state_and_sensors_whichever_plant_runs() -> None:
    sc = load_scenario("tip-in")
    a, b = PlantRunner(sc, compiled=False), PlantRunner(sc, compiled=True)
    for cmd_n in (4000.0, 900.0, 900.0, 2500.0):
        for r in (a, b):
            r.advance(cmd_n, 10)
        assert b.state == pytest.approx(a.state, rel=1e-12)
        assert b.sensor_values() == a.sensor_values()
        assert b.sensor_raw(clamp_actual_status=1) == a.sensor_raw(clamp_actual_status=1)
        assert b.engine_torque_nm == a.engine_torque_nm
    assert (a.backend, b.backend) == ("python", "compiled (numba)")
    for key in (*SERIES, RIGID_ACCEL):
        np.testing.assert_allclose(b.arrays()[key], a.arrays()[key], rtol=1e-12)


def test_a_runner_stops_at_the_end_of_the_scenario_in_both_plants() -> None:
    sc = load_scenario("tip-in").with_overrides(event_s=0.005, duration_s=0.015)
    for flag in (False, True):
        r = PlantRunner(sc, compiled=flag)
        r.advance(4000.0, 10)
        r.advance(4000.0, 10)
        assert r.done and r.k == 15 and len(r.arrays()["t_s"]) == 15


def test_the_constants_cross_into_compiled_code_as_an_array_unchanged() -> None:
    c = PlantModel(default_params(), 2, mass_kg=1800.0).constants
    assert compiled.constants_from_array(np.array(c, dtype=float)) == c


def test_the_environment_chooses_the_plant(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(compiled.ENV_VAR, "python")
    assert not compiled.use_compiled(10**9, many_runs=True)
    monkeypatch.setenv(compiled.ENV_VAR, "compiled")
    assert compiled.use_compiled(1)
    monkeypatch.setenv(compiled.ENV_VAR, "auto")
    assert not compiled.use_compiled(compiled.AUTO_MIN_STEPS - 1)
    assert compiled.use_compiled(compiled.AUTO_MIN_STEPS)
    assert compiled.use_compiled(1, many_runs=True)
    assert not compiled.use_compiled(10**9, many_runs=True, node=True)  # a rig's node
    monkeypatch.setenv(compiled.ENV_VAR, "compiled")
    assert compiled.use_compiled(1, node=True)  # ... unless asked
    monkeypatch.setenv(compiled.ENV_VAR, "fast")
    with pytest.raises(ValueError, match="ANTISHUFFLE_PLANT=fast: expected auto, python or"):
        compiled.use_compiled(1)


def test_the_machine_code_is_cached_per_version_of_the_physics(tmp_path, monkeypatch) -> None:
    """numba keys its cache on the compiled function's own file only; ours is keyed on every
    source the kernels are built from, so an edit to the physics cannot load stale code. And
    numba writes where we point it (this fails if it stops reading its configuration)."""
    here = compiled.cache_dir()
    assert here.name and here.is_dir()
    compiled.advance_kernel()
    assert any(here.rglob("*_advance*.nbi")), "numba wrote its cache elsewhere"
    sources = compiled._sources()
    copies = []
    for path in sources:
        copy = tmp_path / path.name
        copy.write_bytes(path.read_bytes())
        copies.append(copy)
    monkeypatch.setattr(compiled, "_sources", lambda: copies)
    assert compiled.cache_dir() == here
    copies[0].write_text(copies[0].read_text() + "\n# an edit\n")
    assert compiled.cache_dir() != here


@pytest.mark.parametrize("name", ["tip-in", "tip-out", "tip-in-backlash"])
def test_the_pedal_trace_is_the_scenario_pedal_at_every_step(name: str) -> None:
    p = default_params()
    for sc in (load_scenario(name), load_scenario(name).with_overrides(ramp_s=0.0),
               load_scenario(name).with_overrides(event_s=0.0)):
        h, n = p.step_s, int(round(sc.duration_s / p.step_s)) + 1
        trace = sc.pedal_trace_pct(h, n, p)
        assert trace.tolist() == [sc.pedal_pct(k * h, p) for k in range(n)]


def test_the_plant_record_is_one_row_per_step_in_series_order() -> None:
    """And the rigid car's acceleration derived from it (plant.quasi_static)."""
    r = PlantRunner(load_scenario("tip-in"), compiled=True)
    r.advance(4000.0, 3)
    arrays = r.arrays()
    assert list(arrays) == [*SERIES, RIGID_ACCEL]
    assert arrays["t_s"].tolist() == pytest.approx([0.001, 0.002, 0.003])


def test_a_home_that_cannot_hold_the_cache_compiles_in_memory(tmp_path, monkeypatch):
    import numba

    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocked))  # the cache folder cannot be made
    kernel = compiled._cached(numba, compiled.constants_from_array)
    c = PlantModel(default_params(), 1).constants
    assert kernel(np.array(c, dtype=float)) == c
