"""A few area-patrol nodes' cores joined by faulty links, for the flood's unit and property
tests: a tiny area, its owners (two grid columns a node), and :class:`Net`, which carries the
cores' floods, echoes and acknowledgements under a fault schedule on a manual clock."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from netguide.patrol.area.blocks import build_block_graph
from netguide.patrol.area.events import Event
from netguide.patrol.area.finegraph import FineGraph
from netguide.patrol.area.flood import AckTo, AreaWorld, EchoTo, FloodTo, Out, PatrolCore, Report
from netguide.patrol.area.grid import grid_from_array, uniform_costs
from netguide.patrol.area.initialization import initialize
from netguide.patrol.area.reliable import MAX_RETRY_S
from netguide.patrol.area.stc import generate_cycle

LINE = {0: [1], 1: [0, 2], 2: [1]}
TRIANGLE = {0: [1, 2], 1: [0, 2], 2: [0, 1]}
RING = {0: [1, 3], 1: [0, 2], 2: [1, 3], 3: [0, 2]}
STAR = {0: [1, 2, 3], 1: [0], 2: [0], 3: [0]}


def area(nodes: int = 3, detectors: Iterable[int] = ()) -> AreaWorld:
    """A ``2 * nodes`` x 4 open grid, two robots, one event at patrol time 0 on a cell of each
    node of ``detectors``."""
    grid = grid_from_array(np.ones((4, 2 * nodes), dtype=bool))
    costs = uniform_costs((4, 2 * nodes))
    cycle = generate_cycle(build_block_graph(grid), costs).cycle
    graph = FineGraph(grid, costs)
    init = initialize(graph, cycle, [(0, 0), (2 * nodes - 1, 3)])
    cells = tuple(graph.cells)
    ids = {c: i for i, c in enumerate(cells)}
    events = tuple(
        Event(next(c for c in cycle.cells if c[0] // 2 == n), 0.0, 1.0, 50.0)
        for n in sorted(detectors)
    )
    return AreaWorld(grid, costs, cycle, init, events, {0: 10, 1: 11}, 3.0, 1.0, cells, ids)


def owner(a: AreaWorld) -> np.ndarray:
    """Node ``n`` owns grid columns ``2n`` and ``2n + 1``."""
    return np.array([c[0] // 2 for c in a.cells], dtype=np.int32)


@dataclass
class Clock:
    t: float = 0.0

    def __call__(self) -> float:
        return self.t


def cores(a: AreaWorld, links: dict[int, list[int]], clock: Clock) -> dict[int, PatrolCore]:
    """One started core per node of ``links``, all on ``clock``."""
    own = owner(a)
    out = {n: PatrolCore(n, a, owner=own, neighbours=nb, wall=clock) for n, nb in links.items()}
    for c in out.values():
        c.start([0.0, 0.0])
    return out


#: what the network does to the next message: ``(fate, pick)``; ``fate`` is ``ok``, ``drop``,
#: ``dup`` (delivered twice) or ``wait`` (time passes, retries go out); ``pick`` chooses which
#: message in flight goes next (reordering)
Fate = tuple[str, int]


@dataclass
class Net:
    """Cores joined by links; :meth:`run` applies a fault schedule, then delivers everything."""

    cores: dict[int, PatrolCore]
    clock: Clock
    flight: list[tuple[int, Out]] = field(default_factory=list)
    reports: dict[int, list[Report]] = field(default_factory=dict)
    dropped: int = 0

    def post(self, src: int, outs: Sequence[Out]) -> None:
        for o in outs:
            if isinstance(o, Report):
                self.reports.setdefault(src, []).append(o)
            elif isinstance(o, FloodTo | EchoTo | AckTo):
                self.flight.append((src, o))

    def deliver(self, src: int, o: Out) -> None:
        if isinstance(o, FloodTo):
            c = self.cores[o.dst]
            self.post(o.dst, c.flood(src, o.cycle, o.origin, o.disturbance, detected=o.detected))
        elif isinstance(o, EchoTo):
            self.post(o.dst, self.cores[o.dst].echo(src, o.origin, o.order))
        elif isinstance(o, AckTo):
            self.post(o.dst, self.cores[o.dst].ack(src, o.what, o.origin, o.order))

    def wait(self) -> None:
        """The longest retry wait passes: every core sends what fell due."""
        self.clock.t += MAX_RETRY_S
        for n, c in self.cores.items():
            self.post(n, c.resend())

    def tick(self, cycle: int) -> None:
        for n, c in self.cores.items():
            s = c.schedule
            self.post(n, c.tick(cycle, (s.t0 if s is not None else 0.0) + cycle))

    def run(self, fates: Sequence[Fate] = (), limit: int = 20_000) -> None:
        """Apply ``fates`` one message (or wait) each, then deliver in order, retrying, until
        nothing is in flight and nothing waits for an acknowledgement."""
        todo = iter(fates)
        for _ in range(limit):
            if not self.flight:
                if all(c.next_resend() is None for c in self.cores.values()):
                    return
                self.wait()
                continue
            fate, pick = next(todo, ("ok", 0))
            if fate == "wait":
                self.wait()
                continue
            src, o = self.flight.pop(pick % len(self.flight))
            if fate == "drop":
                self.dropped += 1
                continue
            self.deliver(src, o)
            if fate == "dup":
                self.deliver(src, o)
        raise AssertionError(f"the flood did not settle within {limit} steps")


def outcome(net: Net, until: float = 3.0) -> dict[int, tuple[object, ...]]:
    """What each node ends with: disturbances applied, floods done and open, a report still
    held, messages unacknowledged, the reports it sent (what they detected) and its replica's
    event reports ``until`` after the patrol start."""
    out: dict[int, tuple[object, ...]] = {}
    for n, c in net.cores.items():
        s = c.schedule
        assert s is not None
        s.advance(s.t0 + until)
        sent = tuple(tuple(d.order for d in r.detected) for r in net.reports.get(n, []))
        out[n] = (
            c.counts.get("disturbances", 0),
            frozenset(c.done),
            len(c.floods),
            c.holding,
            len(c.outbox),
            sent,
            tuple(s.event_reports),
        )
    return out
