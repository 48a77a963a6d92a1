"""The calibration is computed (Eq. 33's gains are the design model's DC gains), inspectable,
and round-trips through its file."""

import json

import pytest

from ecu.calibration import Calibration, CalibrationError, calibrate, desired_accel_gains


def test_desired_accel_gains_are_the_design_model_dc_gains(vehicle):
    gf, gt = desired_accel_gains(vehicle, 1)
    assert gf == pytest.approx(0.074597, rel=1e-4)  # hil model --gear 1
    assert gt == pytest.approx(-0.0057471, rel=1e-4)


def test_integer_gains_per_gear(vehicle, cal):
    for g in (1, 2, 3):
        gf, gt = desired_accel_gains(vehicle, g)
        gc = cal.gear(g)
        assert gc.gf_q16 / 65536 * 1e-3 / 1e-2 == pytest.approx(gf, rel=1e-4)
        assert gc.gt_q16 / 65536 * 1e-3 / 1e-2 == pytest.approx(-gt, rel=1e-3)
    assert cal.gear(0) is None


def test_round_trip_through_a_file(tmp_path, cal):
    path = tmp_path / "cal.json"
    cal.save(path)
    again = Calibration.load(path)
    assert again == cal or again.to_json() == cal.to_json()
    assert json.loads(path.read_text())["gain_tip_in"] == 2500


def test_a_bad_file_names_the_field(tmp_path, cal):
    data = json.loads(cal.to_json())
    data["gain_max"] = 1.5
    with pytest.raises(CalibrationError, match="gain_max = 1.5: expected an integer"):
        Calibration.from_json(json.dumps(data))
    with pytest.raises(CalibrationError, match="not valid JSON"):
        Calibration.from_json("{")


def test_5_ms_task_period_halves_per_step_constants(vehicle):
    c10, c5 = calibrate(vehicle, 0.010), calibrate(vehicle, 0.005)
    assert c5.accel_window_steps == 2 * c10.accel_window_steps
    assert c5.dt_q8 * 2 == c10.dt_q8
    assert c5.sched_nobl_steps == 2 * c10.sched_nobl_steps


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"schedule": "fast"}, "schedule 'fast'"),
    ({"gain_form": "outside"}, "gain_form 'outside'"),
    ({"task_period_s": 0.1}, "task period"),
])
def test_bad_options_are_rejected(vehicle, kwargs, needle):
    with pytest.raises(CalibrationError, match=needle):
        calibrate(vehicle, **kwargs)
