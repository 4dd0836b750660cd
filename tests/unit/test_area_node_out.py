"""A node out of the area patrol (docs/area-patrol.md, "Node faults"), on three cores by hand:
when the middle node goes silent in a cycle and the cycle is ticked again without it, its
neighbours adopt its cells, the robots get the moves they get without faults, one itinerary
each a cycle, and the event on the silent node's cell is detected in its cycle by an adopter
and reaches every live replica."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from netguide.patrol.area.events import Event
from netguide.patrol.area.flood import AreaWorld, Moves, Out, PatrolCore, Report
from tests.helpers_area import Clock, Net, area, owner

LINE = {0: [1], 1: [0, 2], 2: [1]}
SILENT_AT = 3


def _world() -> AreaWorld:
    a = area(3)
    cell = next(c for c in a.cycle.cells if c[0] == 3)  # a cell of node 1 (columns 2, 3)
    return replace(a, events=(Event(cell, 4.0, 1.0, 50.0),))


def _owners(a: AreaWorld) -> Callable[[frozenset[int]], tuple[np.ndarray, list[int]]]:
    base = owner(a)

    def owners(down: frozenset[int]) -> tuple[np.ndarray, list[int]]:
        if not down:
            return base, []
        # node 1's column 2 goes to node 0, column 3 to node 2; they become neighbours
        cols = np.array([c[0] for c in a.cells])
        out = base.copy()
        out[cols == 2], out[cols == 3] = 0, 2
        return out, []

    return owners


def _run(
    silent: bool, cycles: int = 9
) -> tuple[dict[tuple[int, int], list[tuple[int, Moves]]], Net]:
    a = _world()
    clock = Clock()
    owners = _owners(a)
    made = {}
    for n, nb in LINE.items():

        def mine(down: frozenset[int], n: int = n) -> tuple[np.ndarray, list[int]]:
            own, _ = owners(down)
            nbs = [m for m in (0, 2) if m != n] if down else LINE[n]
            return own, nbs

        c = PatrolCore(n, a, owner=owner(a), neighbours=nb, wall=clock, owners=mine)
        c.start([0.0, 0.0])
        made[n] = c
    net = Net(made, clock)
    moves: dict[tuple[int, int], list[tuple[int, Moves]]] = {}

    def post(n: int, outs: list[Out]) -> None:
        for o in outs:
            if isinstance(o, Moves):
                moves.setdefault((o.robot, o.cycle), []).append((n, o))
        net.post(n, [o for o in outs if not isinstance(o, Moves)])

    for cycle in range(cycles):
        now = made[0].schedule.t0 + cycle  # type: ignore[union-attr]
        out_now = silent and cycle >= SILENT_AT
        for n, c in made.items():
            if not (out_now and n == 1):  # the silent node answers nothing
                post(
                    n,
                    c.tick(
                        cycle, now, frozenset({1}) if cycle > SILENT_AT and silent else frozenset()
                    ),
                )
        if out_now and cycle == SILENT_AT:  # the re-tick without it
            for n in (0, 2):
                post(n, made[n].tick(cycle, now, frozenset({1})))
        net.run()
    return moves, net


def test_the_adopters_move_the_robots_as_without_faults_and_detect_the_event() -> None:
    clean, _ = _run(silent=False)
    faulty, net = _run(silent=True)
    assert all(len(v) == 1 for v in faulty.values())  # one itinerary a robot a cycle
    assert {k: v[0][1].arrivals for k, v in faulty.items()} == {
        k: v[0][1].arrivals for k, v in clean.items()
    }
    # node 1 guided robots before it went silent; from then on, its adopters did
    took = {k for k, v in faulty.items() if v[0][0] != clean[k][0][0]}
    assert took and all(clean[k][0][0] == 1 and k[1] >= SILENT_AT for k in took)
    assert all(v[0][0] != 1 for k, v in faulty.items() if k[1] >= SILENT_AT)
    detected = {n: [d.order for r in rs for d in r.detected] for n, rs in net.reports.items()}
    assert detected[0] + detected[2] == [0] and 0 not in detected.get(1, [])
    for n in (0, 2):
        assert net.cores[n].counts["disturbances"] == 1
        assert net.cores[n].counts["vertices_adopted"] > 0
    assert isinstance(net.reports[0][-1], Report)


def test_a_restarted_node_that_caught_up_moves_the_robots_as_if_it_never_left() -> None:
    clean, net = _run(silent=False)
    a = _world()
    fresh = PatrolCore(1, a, owner=owner(a), neighbours=LINE[1], wall=Clock())
    event = next(d for r in net.reports[1] for d in r.detected)  # what the others knew
    t0 = net.cores[1].schedule.t0  # type: ignore[union-attr]
    fresh.catch_up([0.0, 0.0], [event], cycle=5, prev=t0 + 5)
    again: dict[tuple[int, int], tuple[tuple[float, int], ...]] = {}
    for cycle in range(6, 9):
        for o in fresh.tick(cycle, t0 + cycle):
            if isinstance(o, Moves):
                again[(o.robot, o.cycle)] = o.arrivals
    before = {k: v[0][1].arrivals for k, v in clean.items() if v[0][0] == 1 and k[1] >= 6}
    assert again == before and before
    assert fresh.counts["disturbances"] == 1 and not fresh.floods  # nothing detected again


def test_a_robot_that_just_crossed_into_a_region_gets_its_moves_from_that_region() -> None:
    """A tick a hair before an arrival (float error): the arrival went out in the cycle
    before, so the robot stands on the new cell, and the new cell's owner sends its moves."""
    a = area(3)
    own = owner(a)
    made = {n: PatrolCore(n, a, owner=own, neighbours=nb, wall=Clock()) for n, nb in LINE.items()}
    for c in made.values():
        c.start([0.0, 0.0])
    s = made[0].schedule
    assert s is not None
    arr = s.arrivals(0, s.t0, s.t0 + 30)
    i = next(
        i
        for i in range(1, len(arr))
        if own[a.ids[arr[i][1]]] != own[a.ids[arr[i - 1][1]]] and arr[i][0] > s.t0 + 2
    )
    when, cell = arr[i]
    prev, now = when - 1e-12, when + 1.0
    senders = set()
    for n, c in made.items():
        cs = c.schedule
        assert cs is not None
        cs.advance(now)
        if any(isinstance(m, Moves) and m.robot == 0 for m in c._moves(cs, 9, prev, now)):
            senders.add(n)
    assert senders == {int(own[a.ids[cell]])}
