"""The vertex owner's rules: one winner per claimed vertex, queue heads, acceleration grants."""

from netguide.nodes import arbitration as arb
from netguide.nodes.protocol import Report, Selection, Status
from netguide.nodes.roadmap import Roadmap

# a path 0 - 1 - 2 - 3 - 4
LINE = Roadmap.from_edges(
    [(float(x), 0.0) for x in range(5)], [(i, i + 1) for i in range(4)], directed=False
)


def sel(robot, vertex, target=None, follow=None, prio=(0, 0)):
    return Selection(robot, vertex, target, follow, prio)


def report(robot, vertex, goal, start=None, **kw):
    return Report(robot, vertex, None, goal, vertex if start is None else start, **kw)


def test_the_claim_of_highest_priority_wins_each_vertex():
    claims = [
        sel(1, 1, target=2, prio=(3, -1)),
        sel(2, 3, target=2, prio=(5, -2)),
        sel(3, 3, target=4, prio=(1, -3)),
        sel(4, 0, target=1, prio=(9, -4)),  # not one of this owner's vertices
        sel(5, 4, target=None),
    ]
    v = arb.check_claims(claims, vertices={2, 4})
    assert v.ok == {2: True, 1: False, 3: True}
    assert v.claimed == {2, 4}
    assert v.losers == 1


def test_equal_priorities_keep_the_first_claim():
    v = arb.check_claims([sel(7, 1, target=2), sel(3, 3, target=2)], vertices={2})
    assert v.ok == {7: True, 3: False}


def test_priority_is_remaining_distance_then_lower_id():
    near, far = report(1, 3, goal=4), report(2, 1, goal=4)
    assert arb.priority(LINE, far) > arb.priority(LINE, near)
    assert arb.priority(LINE, report(1, 1, goal=4)) > arb.priority(LINE, report(2, 1, goal=4))
    queued = Report(5, None, None, 4, 0, status=Status.QUEUED)
    assert arb.priority(LINE, queued) == (4, -5)


def test_queue_heads_first_in_then_lower_id():
    qs = [
        Report(4, None, None, 4, 0, status=Status.QUEUED, queued_since=2),
        Report(9, None, None, 4, 0, status=Status.QUEUED, queued_since=1),
        Report(2, None, None, 4, 0, status=Status.QUEUED, queued_since=1),
        Report(1, None, None, 0, 4, status=Status.QUEUED, queued_since=5),
    ]
    heads = arb.queue_heads(qs)
    assert {v: q.robot for v, q in heads.items()} == {0: 2, 4: 1}


def test_ring_and_yielding_to_traffic():
    assert arb.ring(LINE, 2, 1, inside=range(5)) == {1, 3}
    assert arb.ring(LINE, 2, 2, inside={1, 2, 3, 4}) == {1, 3, 4}
    goals = {8: 4, 9: 0}
    assert arb.wanted(LINE, 2, {1: 8}, goals.__getitem__)  # robot 8 on 1 heads through 2
    assert not arb.wanted(LINE, 2, {1: 9}, goals.__getitem__)  # robot 9 on 1 heads away


def test_follow_only_an_occupied_vertex_closer_to_the_goal():
    assert arb.follow_vertex(LINE, 1, 4, occupied={2}) == 2
    assert arb.follow_vertex(LINE, 1, 4, occupied={0}) is None
    assert arb.follow_vertex(LINE, 4, 4, occupied={3}) is None


def test_acceleration_goes_to_the_best_follower_and_never_swaps():
    followers = [
        sel(1, 1, follow=2, prio=(3, -1)),
        sel(2, 3, follow=2, prio=(5, -2)),
        sel(3, 4, follow=3, prio=(1, -3)),
        sel(4, 0, target=1, follow=1),  # moves: not a follower
    ]
    leaving = {2: 3, 3: arb.EXIT}
    grants = arb.acceleration_grants(followers, {1, 2, 3}, leaving.get)
    # robot 2 stands on 3, where the robot on 2 goes: it would swap, so robot 1 follows
    assert grants == [(1, 2), (3, 3)]
    assert arb.acceleration_grants(followers, {1, 2, 3}, lambda w: None) == []
