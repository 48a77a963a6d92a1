"""Fuzzing (the regular-suite size; ``python -m hil.studies.fuzz --frames 100000`` is the full
one)."""

from hil.studies.fuzz import fuzz_nodes


def test_random_frames_never_crash_a_node_or_push_an_output_out_of_range():
    nodes = fuzz_nodes(5000)
    assert nodes.count >= 5000
    assert nodes.ecu.rx.unknown_frames > 0  # the fuzz did reach the rejecting paths
    assert nodes.ecu.stats.steps >= 500
    assert nodes.ecu.stats.sent.get("XCP_RES", 0) > 0  # and the XCP slave, which answered
    assert nodes.ecu.cal == nodes.cal  # without the key, no calibration change got through
