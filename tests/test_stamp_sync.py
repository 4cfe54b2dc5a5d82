"""The shared pairing queue: items wait for the odometry of their own time."""

from anymal_prior_policy.stamp_sync import PairingQueue, References


def test_items_wait_for_their_own_reference_in_order():
    refs = References(keep=20)
    q = PairingQueue(refs, max_pending=20)
    refs.add(0.00, "odom0")
    q.push(0.02, "js1")
    q.push(0.04, "js2")  # both arrived before the odometry between them
    assert list(q.ready()) == []  # nothing may pair with odom0: it is older than both
    refs.add(0.02, "odom1")
    assert [(t, i, r) for t, i, r in q.ready()] == [(0.02, "js1", (0.02, "odom1"))]
    refs.add(0.04, "odom2")
    assert [(i, r[1]) for _, i, r in q.ready()] == [("js2", "odom2")]
    assert len(q) == 0


def test_stale_or_too_many_items_go_with_the_nearest_there_is():
    refs = References()
    q = PairingQueue(refs, max_pending=2)
    refs.add(1.0, "old")
    q.push(2.0, "a")
    assert list(q.ready(release_before=1.5)) == []  # not yet older than the release bound
    assert [(i, r[1]) for _, i, r in q.ready(release_before=2.5)] == [("a", "old")]
    for k in range(3):
        q.push(3.0 + k, f"b{k}")
    out = list(q.ready())
    assert [i for _, i, _ in out] == ["b0"] and len(q) == 2  # only the excess is released
    empty = PairingQueue(References())
    empty.push(0.0, "x")
    assert [(i, r) for _, i, r in empty.ready(release_before=1.0)] == [("x", None)]


def test_references_arrive_out_of_order():
    refs = References(keep=3)
    for t in (0.3, 0.1, 0.2):
        refs.add(t, t)
    assert refs.newest == 0.3 and refs.nearest(0.12) == (0.1, 0.1)
    refs.add(0.4, 0.4)  # keeps the last 3 added
    assert refs.nearest(0.0) == (0.1, 0.1) and refs.nearest(0.35) == (0.4, 0.4)  # 0.3 (added first) is gone
