"""Approximate-time matching: the nearest partner within the slop, when it is decided, what is dropped."""

import pytest

from egonav.sync import NearestSync


def test_a_reference_waits_until_every_stream_has_reached_its_time():
    sync = NearestSync(["depth"], slop_s=0.02)
    assert sync.add("depth", 0.99, "d0") == []
    assert sync.add_reference(1.00, "c1") == []  # a nearer depth may still come
    (match,) = sync.add("depth", 1.005, "d1")
    assert (match.stamp_s, match.message, match.partners) == (1.00, "c1", {"depth": "d1"})


def test_the_nearest_partner_wins_and_each_stream_is_matched():
    sync = NearestSync(["depth", "odometry"], slop_s=0.05)
    sync.add("odometry", 0.96, "o0")
    sync.add("odometry", 0.99, "o1")
    sync.add_reference(1.0, "c")
    assert sync.add("depth", 1.03, "d_late") == []  # odometry has not reached 1.0 yet
    (match,) = sync.add("odometry", 1.02, "o2")
    assert match.partners == {"depth": "d_late", "odometry": "o1"}  # 0.99 is nearer 1.0 than 1.02


def test_a_reference_without_a_partner_in_the_slop_is_dropped_and_counted():
    sync = NearestSync(["depth"], slop_s=0.01)
    sync.add_reference(1.0, "c1")
    assert sync.add("depth", 1.05, "d") == []
    assert sync.dropped == {"depth": 1}


def test_a_stream_that_stops_does_not_hold_the_references_forever():
    sync = NearestSync(["depth"], slop_s=0.02, patience_s=0.5)
    sync.add("depth", 0.995, "d")
    sync.add_reference(1.0, "c1")
    sync.add_reference(1.2, "c2")
    matches = sync.add_reference(1.6, "c3")  # depth silent for 0.6 s past c1: c1 decided with what it has
    assert [m.message for m in matches] == ["c1"] and matches[0].partners == {"depth": "d"}


def test_without_other_streams_every_reference_matches_at_once():
    sync = NearestSync([], slop_s=0.0)
    assert [m.message for m in sync.add_reference(3.0, "c")] == ["c"]


def test_an_unknown_stream_and_a_negative_slop_are_refused():
    with pytest.raises(ValueError, match="slop"):
        NearestSync(["depth"], slop_s=-1.0)
    with pytest.raises(KeyError, match="odometry"):
        NearestSync(["depth"], slop_s=0.1).add("odometry", 0.0, "o")
