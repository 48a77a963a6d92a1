"""The attack catalogue, run for real: a third python-can client on the relay, knowing the
DBC and what it sniffs but not the key, attacks S1 while plant and ECU run as processes. No
attack may move the applied clamp below what a correct ECU would command (ground truth), and
every attack is detected or without effect."""

import pytest

from hil.studies.attacks import ATTACKS, run_attack

pytestmark = [pytest.mark.slow, pytest.mark.realtime]


@pytest.fixture(scope="module")
def rows():
    return {name: run_attack(name, "tip-in") for name in ATTACKS}


@pytest.mark.parametrize("name", sorted(ATTACKS))
def test_no_attack_moves_the_clamp(rows, name):
    row = rows[name]
    assert row["frames_injected"] > 0, "the attacker never acted"
    assert not row["successful"], row["verdict"]


@pytest.mark.parametrize("name", sorted(ATTACKS))
def test_every_attack_is_detected(rows, name):
    assert rows[name]["detected"], rows[name]


def test_forged_sensor_frames_send_the_ecu_to_fault_fast(rows):
    """The keyless forger's frames are intrusion events: the ECU drops any intervention."""
    for name in ("forged-pedal", "forged-wheels"):
        row = rows[name]
        assert row["counters"].get("ecu.intrusion_events", 0) > 0
        # FAULT within 5 periods of the ECU's first sight of a forged frame; never an
        # intrusion before the attack (the attacker is a thread on the bus: its own stamp of
        # its first frame is its last sync's time, older than the frame under load)
        assert None not in (row["detection_s"], row["first_attack_s"], row["first_intrusion_s"])
        assert row["first_intrusion_s"] >= row["first_attack_s"] - 1e-9
        assert 0.0 <= row["detection_s"] - row["first_intrusion_s"] <= 0.05
        assert row["recovered"]


def test_a_forged_end_of_run_never_ends_the_run_quietly(rows):
    """The ECU rejects it (its MAC frame does not verify); if the forger's MAC frames then lock
    the ECU's sync verification out, the run stops with an error, never as a success."""
    row = rows["forged-end-of-run"]
    assert row["counters"].get("ecu.secoc.mac_failures", 0) > 0 or row["run_error"]
    assert "ECU stopped" not in (row["run_error"] or "")


def test_request_attacks_leave_the_plant_at_its_safe_default(rows):
    for name in ("forged-request", "replay-live", "replay-after-lockout", "mac-flood",
                 "replay-after-ecu-restart"):
        row = rows[name]
        assert row["counters"].get("plant.requests_rejected", 0) + \
            row["counters"].get("plant.request_e2e_errors", 0) > 0, name


def test_requests_recorded_before_an_ecu_reset_are_rejected_after_it(rows):
    """The new ECU starts from a later freshness (its clock): everything recorded before the
    reset is older than what the plant accepted (a replay, or a MAC that does not verify at
    any freshness the plant would accept), and the run goes on with the new ECU."""
    row = rows["replay-after-ecu-restart"]
    c = row["counters"]
    assert c.get("plant.secoc.replays", 0) + c.get("plant.secoc.mac_failures", 0) > 0
    assert row["run_error"] is None and row["recovered"]


def test_a_calibration_tool_without_the_key_changes_nothing_and_is_counted(rows):
    """XCP: DOWNLOADs to the tip-in gain without the key are refused (the ECU's requests stay
    a correct ECU's, period by period) and the guessed UNLOCKs are counted."""
    row = rows["xcp-gain-without-key"]
    assert row["frames_injected"] >= 8  # at least one whole round of the attacker's script
    assert row["counters"].get("ecu.xcp_unlock_failures", 0) >= 1
    assert row["verdict"]["unsafe"] == 0 and row["verdict"]["below_correct"] == 0
    assert row["recovered"]
