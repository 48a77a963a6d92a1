"""Opening a bus from the usual options: interface keyword arguments as NAME=VALUE, and one
clear line for anything wrong."""

import pytest

from canlink.bus import BusOpenError, open_bus, parse_bus_options


def test_bus_options_become_typed_keyword_arguments():
    assert parse_bus_options(["bitrate=500000", "batch_tx=true", "poll_s=0.002",
                              "fd=False", "name=rig"]) == {
        "bitrate": 500000, "batch_tx": True, "poll_s": 0.002, "fd": False, "name": "rig"}


@pytest.mark.parametrize("bad", ["bitrate", "=1", "two words=1"])
def test_a_bus_option_without_name_and_value_is_refused(bad):
    with pytest.raises(BusOpenError, match=r"--bus-option .*expected NAME=VALUE"):
        parse_bus_options([bad])


def test_an_unknown_interface_names_the_choices():
    with pytest.raises(BusOpenError, match=r"interface 'nosuch': expected one of .*virtual"):
        open_bus("nosuch", "x")


def test_options_reach_the_interface():
    bus = open_bus("virtual", "test-bus-options", receive_own_messages=True)
    try:
        assert bus.receive_own_messages is True
    finally:
        bus.shutdown()
