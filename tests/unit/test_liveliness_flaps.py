"""Failure detection that a liveliness flap cannot fool (docs/navigate.md "Liveliness flaps",
"Node failover"): the ``flap`` fault, the evidence-of-life rule of :class:`LiveNodes`, the
inbox door telling it who wrote, the hand-overs that survive a flap, and a schedule of the
generator that collides without these rules and not with them."""

from __future__ import annotations

import queue
from pathlib import Path

import numpy as np
import pytest
from helpers_nav import grid, simulate_text

from netguide.nodes.custody import RELAY_CYCLES
from netguide.nodes.failover import HEARTBEAT_BOUND, LiveNodes, Partitions, exposed
from netguide.nodes.failsafe import Occupancy
from netguide.nodes.network import SensorNetwork, lattice_layout
from netguide.nodes.planner import NodePlanner, PlannerParams
from netguide.nodes.protocol import Report, Status
from netguide.runtime.faults import FlapFault, parse_faults
from netguide.runtime.screen import ScreenedQueue, inbox_check
from netguide.runtime.transport import Delivery, LivelinessEvent
from netguide.runtime.wire.messages import Info

RUN = "r1"


def _token(node: int, alive: bool) -> LivelinessEvent:
    return LivelinessEvent(f"@ng/{RUN}/alive/node/{node}", alive)


def _live(**kw: object) -> tuple[LiveNodes, queue.Queue[LivelinessEvent]]:
    sink: queue.Queue[LivelinessEvent] = queue.Queue()
    for n in range(4):
        sink.put(_token(n, True))
    return LiveNodes(sink, me="node/0", **kw), sink  # type: ignore[arg-type]


def test_a_flap_is_parsed_and_hides_the_token_from_its_observers_in_its_window() -> None:
    (f,) = parse_faults(
        [{"kind": "flap", "target": "node/2", "observers": ["node/1", "robot/*"], "cycles": [3, 5]}]
    )
    assert isinstance(f, FlapFault) and f.node == 2
    assert f.hides("node/1", 3) and f.hides("robot/7", 5)
    assert not f.hides("node/1", 2) and not f.hides("node/1", 6)
    assert not f.hides("node/3", 4)  # not an observer
    everyone = FlapFault(kind="flap", target="node/2", cycles=(0, 9))
    assert everyone.hides("node/0", 1) and not everyone.hides("node/2", 1)  # not itself


@pytest.mark.parametrize(
    ("item", "words"),
    [
        ({"kind": "flap", "target": "robot/2", "cycles": [1, 2]}, "target"),
        ({"kind": "flap", "target": "node/2", "cycles": [5, 2]}, "cycles [5, 2]"),
        ({"kind": "flap", "target": "node/2"}, "cycles"),
    ],
)
def test_a_bad_flap_gets_one_line_naming_the_field(item: dict[str, object], words: str) -> None:
    with pytest.raises(ValueError) as err:
        parse_faults([item])
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("faults[0") and words in msg


def test_a_gone_token_is_a_death_only_after_the_node_was_silent_past_the_bound() -> None:
    live, sink = _live()
    live.take(0)
    sink.put(_token(2, False))
    live.heard(2, 4)
    assert not live.take(5) and 2 not in live.dead  # heard one cycle ago: alive
    assert 2 not in live.dead
    live.take(4 + HEARTBEAT_BOUND)
    assert 2 not in live.dead  # silent for exactly the bound
    assert live.take(5 + HEARTBEAT_BOUND) and live.dead == {2}
    live.heard(2, 7)  # a message came after all: alive again, its token notwithstanding
    assert live.take(8) and live.dead == frozenset()


def test_without_the_evidence_rule_a_gone_token_alone_is_a_death() -> None:
    live, sink = _live(evidence=False)
    live.take(0)
    sink.put(_token(2, False))
    live.heard(2, 4)
    assert live.take(5) and live.dead == {2}


def test_a_flap_hides_a_token_only_from_its_observers_and_messages_outweigh_it() -> None:
    flap = FlapFault(kind="flap", target="node/3", observers=["node/0"], cycles=(2, 9))
    live, _ = _live(flaps=[flap])
    live.heard(3, 1)
    live.take(2)
    assert 3 not in live.dead and live.flapped == 1  # hidden, but heard a cycle ago
    live.take(2 + HEARTBEAT_BOUND)
    assert 3 in live.dead  # hidden and silent past the bound
    live.heard(3, 5)
    live.take(6)
    assert 3 not in live.dead
    live.take(10)
    assert 3 not in live.dead  # the flap is over: its token is there
    other, _ = _live(flaps=[flap])
    other.me = "node/1"
    other.flaps = tuple(f for f in [flap] if f.hides("node/1", f.cycles[0]))
    other.take(5)
    assert other.dead == frozenset() and other.flapped == 0


def test_a_token_that_went_and_came_back_unnoticed_is_a_restart_to_tell() -> None:
    live, sink = _live()
    live.take(0)
    live.heard(1, 0)
    sink.put(_token(1, False))
    sink.put(_token(1, True))
    live.take(1)
    assert live.dead == frozenset() and live.take_returned() == {1}
    assert live.take_returned() == set()


def test_the_inbox_door_counts_a_non_neighbours_message_as_evidence_of_life() -> None:
    heard: list[tuple[int, int]] = []
    q = ScreenedQueue(inbox_check(0, [1], None, lambda n, c: heard.append((n, c))))

    def info(src: str, cycle: int) -> Info:
        return Info(run=RUN, cycle=cycle, phase="info", src=src, reports=b"")

    q.put(Delivery("ng/r1/n/0/from/2/info", info("node/2", 7), 10))  # type: ignore[arg-type]
    q.put(Delivery("ng/r1/n/0/from/2/info", info("node/5", 8), 10))  # type: ignore[arg-type]
    q.put(Delivery("ng/r1/n/0/from/1/info", info("node/1", 9), 10))  # type: ignore[arg-type]
    q.put(Delivery("ng/r1/n/0/from/1/info", info("node/3", 9), 10))  # type: ignore[arg-type]
    assert heard == [(2, 7), (1, 9)]  # a message whose writer is not its key's is no evidence
    assert q.rejected == {"non_neighbour": 2, "spoofed": 1} and q.qsize() == 1


def test_a_hand_over_to_a_node_that_noticed_nothing_holds_the_robot_until_seen() -> None:
    mem = Occupancy(frozenset({1, 2, 3}))
    mem.begin(10)
    mem.suspect(7, since=9, vertex=2)
    assert mem.blocked() == {2}
    mem.begin(11)
    mem.seen(7, 3)
    assert mem.blocked() == set()
    mem.begin(12)
    mem.suspect(7, since=11, vertex=2)  # seen since the sender's knowledge: nothing to hold
    mem.suspect(8, since=11, vertex=9)  # not this node's vertex
    assert mem.blocked() == {3}  # robot 7 not heard this cycle: its own vertex only


def test_a_hold_is_released_by_a_relayed_sighting_newer_than_the_hand_over() -> None:
    mem = Occupancy(frozenset({1, 2, 3}))
    mem.begin(10)
    mem.suspect(7, since=10, vertex=2)
    mem.seen_elsewhere(7, 9)  # older than what the hand-over knew: still held
    assert mem.blocked() == {2}
    mem.begin(11)
    mem.seen_elsewhere(7, 10)
    assert mem.blocked() == set() and 7 not in mem.may


def test_a_dead_robot_handed_onto_a_vertex_lies_there_for_good() -> None:
    mem = Occupancy(frozenset({1, 2, 3}))
    mem.retarget(frozenset({1, 2, 3}), gained={3}, suspects=set(), awaiting=set())
    mem.lose(7)
    mem.begin(10)
    mem.suspect(7, since=10, vertex=3)  # dark: a dead robot is no suspect but an obstacle
    mem.settle_dark()
    assert mem.dark == set() and mem.obstacles() == {3} and 3 in mem.blocked()
    mem.begin(11)
    mem.project({}, gone=())
    assert mem.obstacles() == {3}


def test_a_non_neighbours_silence_counts_only_from_when_it_borders() -> None:
    flap = FlapFault(kind="flap", target="node/2", observers=["node/0"], cycles=(0, 30))
    live, _ = _live(flaps=[flap])
    borders = {"now": False}

    def adjacent(n: int, others: frozenset[int]) -> bool:
        return n == 2 and borders["now"]

    live.take(3, adjacent)
    assert live.dead == {2}  # never a neighbour: nothing of it can come here, its token decides
    borders["now"] = True  # another death makes it one: its silence counts from now
    live.take(4, adjacent)
    assert 2 not in live.dead
    live.take(3 + HEARTBEAT_BOUND, adjacent)
    assert 2 not in live.dead
    live.take(4 + HEARTBEAT_BOUND, adjacent)
    assert live.dead == {2}


def test_a_node_back_from_the_dead_exposes_the_vertices_it_would_have_adopted() -> None:
    roadmap = grid(6, 2)
    owner = np.array([0, 0, 0, 1, 1, 1, 0, 0, 0, 1, 1, 1], dtype=np.int32)
    net = SensorNetwork.from_owner(roadmap, np.array([[1.0, 0.5], [4.0, 0.5]]), owner)
    parts = Partitions(roadmap, net)
    mine = set(net.vertices[0])
    assert exposed(parts, 0, frozenset({1}), frozenset()) == mine  # it took node 0's all
    assert exposed(parts, 0, frozenset(), frozenset()) == set()
    assert exposed(parts, 0, frozenset({1}), frozenset({1})) == set()


def test_an_info_names_a_robot_once_whatever_it_hands_back() -> None:
    """A hand-back names every robot a node saw on a neighbour's vertices; its infos still
    name each robot once (a dead one on each vertex it may lie on), so they stay within the
    bound the inbox door enforces (runtime/bounds.py)."""
    roadmap = grid(6, 2)
    net = SensorNetwork.build(roadmap, lattice_layout(roadmap, 2))
    node = NodePlanner(0, roadmap, net, PlannerParams())
    theirs = set(net.vertices[1])
    mine = sorted(net.vertices[0])
    node.assume({0: mine[0], 1: mine[1], 2: min(theirs)})
    node.lose(1)
    node.sightings.sent(0, theirs)  # robot 0 may have gone over; robot 1 died on its way
    node.sightings.sent(1, theirs)
    node.hand_back(set(theirs))
    info = node.start_cycle(
        0, [Report(robot=0, vertex=mine[0], prev=None, goal=mine[0], start=mine[0])]
    )
    (sent,) = info.values()
    for rid in {r.robot for r in sent}:
        kinds = [r.status for r in sent if r.robot == rid]
        assert len(kinds) == 1 or set(kinds) == {Status.LOST}, (rid, kinds)
    assert {r.robot for r in sent} == {0, 1, 2}


def test_a_relayed_sighting_is_passed_on_with_its_cycle_but_not_back_nor_for_ever() -> None:
    roadmap = grid(9, 1)
    owner = np.array([0, 0, 0, 1, 1, 1, 2, 2, 2], dtype=np.int32)
    pos = np.array([[1.0, 0.0], [4.0, 0.0], [7.0, 0.0]])
    net = SensorNetwork.from_owner(roadmap, pos, owner)
    node = NodePlanner(1, roadmap, net, PlannerParams())

    def seen(robot: int, vertex: int, cycle: int) -> Report:
        return Report(robot, vertex, None, vertex, vertex, Status.SEEN, queued_since=cycle)

    node.start_cycle(10, [])
    node.on_info({0: (seen(7, 1, 6),)})  # node 0 passes on what it heard of robot 7 at cycle 6
    info = node.start_cycle(11, [])
    to_2 = [r for r in info[2] if r.robot == 7]
    assert [(r.status, r.vertex, r.queued_since) for r in to_2] == [(Status.SEEN, 1, 6)]
    assert not [r for r in info[0] if r.robot == 7]  # not back where it came from
    node.on_info({0: (seen(7, 1, 11 - RELAY_CYCLES),)})
    info = node.start_cycle(12, [])
    assert not [r for r in info[2] if r.robot == 7]  # too old to pass on


#: a schedule of the kind the generator draws (launch/bench/schedules.py ``flaps``): the grid
#: of the runs across hosts, 20 % loss, and the nodes split in two groups that miss each
#: other's tokens for cycles 2-5, as over two hosts whose routers lose their link
SPLIT = """
seed: 7802
roadmap: {generator: grid, width: 8, height: 8}
sensors: {count: 9}
robots: {count: 16, scenario: boundary, on_arrival: exit, entry: queue}
runtime: {phase_timeout_ms: 300.0}
limits: {max_cycles: 40, stall_cycles: 20}
faults:
  - {kind: drop, links: "*", probability: 0.2}
  - {kind: flap, target: node/0, observers: [node/3, node/4, node/5], cycles: [2, 5]}
  - {kind: flap, target: node/1, observers: [node/3, node/4, node/5], cycles: [2, 5]}
  - {kind: flap, target: node/2, observers: [node/3, node/4, node/5], cycles: [2, 5]}
  - {kind: flap, target: node/3, observers: [node/0, node/1, node/2], cycles: [2, 5]}
  - {kind: flap, target: node/4, observers: [node/0, node/1, node/2], cycles: [2, 5]}
  - {kind: flap, target: node/5, observers: [node/0, node/1, node/2], cycles: [2, 5]}
"""


@pytest.mark.parametrize("flapsafe", [True, False])
def test_a_split_of_the_tokens_collides_without_the_flap_rules_only(
    tmp_path: Path, flapsafe: bool
) -> None:
    """The flap rules are the second line: with the death certificates on, a flap is never
    a death, so they are switched off here to let the flaps make deaths."""
    _, res, check = simulate_text(
        tmp_path / "split.yaml", SPLIT, flapsafe=flapsafe, certified=False
    )
    assert res.faults is not None and res.faults["faults"]["flap"] > 0
    if flapsafe:
        assert check.ok, check.describe()
    else:
        assert check.collisions > 0  # the rules are what holds it


@pytest.mark.parametrize("flapsafe", [True, False])
def test_a_robot_that_misses_every_nodes_token_keeps_reporting_where_it_did(
    tmp_path: Path, flapsafe: bool
) -> None:
    """As in ``run`` (robots/shell.py ``_follow_partition``): every token gone at once is the
    robot's own session, not every node dead, so the simulation does not fail on it."""
    flaps = "\n".join(
        f'  - {{kind: flap, target: node/{n}, observers: ["robot/*"], cycles: [2, 9]}}'
        for n in range(4)
    )
    text = (
        "seed: 3\nroadmap: {generator: grid, width: 6, height: 6}\nsensors: {count: 4}\n"
        "robots: {count: 6, scenario: random}\nlimits: {max_cycles: 20}\n"
        "faults:\n  - {kind: drop, links: 'node/*->*', phases: [ping], probability: 0.6}\n"
        + flaps
        + "\n"
    )
    assert simulate_text(tmp_path / "all.yaml", text, flapsafe=flapsafe)[2].ok
