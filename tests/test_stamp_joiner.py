"""StampJoiner (aec_wire.stamp_joiner): the nodes' join of per-frame messages by stamp, no ROS."""

from __future__ import annotations

from aec_wire.stamp_joiner import StampJoiner


def test_stamp_joiner_emits_complete_sets_once_in_order_and_reports_repeats() -> None:
    done, repeats = [], []
    joiner = StampJoiner(("a", "b"), lambda k, got: done.append((k, got)), repeats.append)
    joiner.put(1, "a", "a1")
    joiner.put(2, "a", "a2")
    joiner.put(2, "b", "b2")  # frame 1 can no longer complete: dropped
    joiner.put(1, "b", "b1")  # late: ignored
    joiner.put(2, "a", "a2 again")
    joiner.put(2, "b", "b2 again")  # the head re-sent frame 2
    joiner.put(3, "b", "b3")
    joiner.put(3, "a", "a3")
    assert done == [(2, {"a": "a2", "b": "b2"}), (3, {"b": "b3", "a": "a3"})]
    assert repeats == [2]
    assert joiner.dropped == 1
