"""Scenarios load from data and bad files are rejected with the field named."""

import pytest

from plant.params import default_params
from plant.scenario import ScenarioError, load_scenario, scenario_names


def test_shipped_scenarios_are_the_paper_names():
    assert {"tip-in", "tip-in-backlash", "tip-out"} <= set(scenario_names())


def test_tip_in_is_the_papers_ramp():
    s = load_scenario("tip-in")
    assert s.engine_torque_nm(0.0) == 10.0
    assert s.engine_torque_nm(s.event_s + 0.05) == pytest.approx(50.0)
    assert s.engine_torque_nm(s.event_s + 0.1) == 90.0
    assert s.pedal_pct(0.0, default_params()) == pytest.approx(12.5)


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(ScenarioError, match="tip-in"):
        load_scenario("no-such-thing")


@pytest.mark.parametrize(("text", "match"), [
    ("gear = 1", "missing field"),
    ("this is not toml", "not valid TOML"),
])
def test_bad_files_are_rejected(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=match):
        load_scenario(str(f))


def test_wrong_type_names_the_field(tmp_path):
    good = (load_scenario("tip-in"))
    f = tmp_path / "s.toml"
    f.write_text(f'gear = "first"\nengine_speed_rpm = 1500\ntorque_from_nm = 10\n'
                 f'torque_to_nm = 90\nramp_s = 0.1\nevent_s = 0.5\n'
                 f'duration_s = {good.duration_s}\n')
    with pytest.raises(ScenarioError, match="'gear'"):
        load_scenario(str(f))


def test_override_gear_out_of_range_is_rejected():
    with pytest.raises(ScenarioError, match="gear 4"):
        load_scenario("tip-in").with_overrides(gear=4)
