"""A tab gets its next update while fewer than ``in_flight`` pushes are not drawn yet, or once
the last has waited ``stall_s``; an echo that is no push number never lets an update go
early."""

from __future__ import annotations

import pytest

from hil.live.pacing import Pacer


def test_the_first_update_goes_at_once():
    assert Pacer().due(0.0)


def test_an_update_waits_for_the_echo_of_the_last():
    pacer = Pacer(stall_s=2.0, in_flight=1)
    n = pacer.push(10.0)
    assert not pacer.due(10.1)
    pacer.echo(n)
    assert pacer.due(10.1)


def test_an_update_goes_anyway_when_the_echo_is_stall_s_late():
    pacer = Pacer(stall_s=2.0, in_flight=1)
    pacer.push(10.0)
    assert not pacer.due(11.99)
    assert pacer.due(12.0)


def test_two_updates_may_be_on_their_way_by_default():
    pacer = Pacer()
    pacer.push(0.0)
    assert pacer.due(0.1)
    pacer.push(0.1)
    assert not pacer.due(0.2)
    pacer.echo(1)
    assert pacer.due(0.2)


def test_an_echo_of_an_older_push_does_not_release_the_newest():
    pacer = Pacer(in_flight=1)
    first = pacer.push(0.0)
    pacer.echo(first)
    pacer.push(0.1)
    pacer.echo(first)  # late, repeated
    assert not pacer.due(0.2)


@pytest.mark.parametrize("echo", [5, -1, 0.5, "1", None, True, [1], float("nan")])
def test_an_echo_that_is_no_push_number_is_ignored(echo):
    pacer = Pacer(in_flight=1)
    pacer.push(0.0)
    pacer.echo(echo)
    assert pacer.drawn == 0 and not pacer.due(0.1)


def test_a_browser_echoing_json_numbers_as_floats_is_understood():
    pacer = Pacer(in_flight=1)
    pacer.push(0.0)
    pacer.echo(1.0)
    assert pacer.due(0.1)
