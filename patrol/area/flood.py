"""An area-patrol node's logic under ``netguide run`` as a pure state machine (docs/area-patrol.md,
"In the runtime"): the replicated schedule, the moves each robot on the node's cells gets, the
detection of events and robot losses, and their spread to every node by an echo algorithm
(Chang's echo algorithm over the 1-hop links: a flood forwarded once by each node, an echo
back along the tree it builds). It takes what the node received and returns what to send; the
transport shell (:mod:`netguide.nodes.area_shell`) moves the messages.

The flood survives loss (docs/area-patrol.md, "A flood that survives loss"): a flood is named
by ``(origin, order)``; every ``Flood`` and ``Echo`` is acknowledged (``AckTo``) and sent
again with bounded back-off (:class:`~netguide.patrol.area.reliable.Outbox`) until it is, or
until the peer's liveliness token is gone; a duplicate, reordered or stale message is
acknowledged again and changes nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from netguide.patrol.area.grid import Cell
from netguide.patrol.area.reliable import Outbox
from netguide.patrol.area.sends import (
    AckTo,
    AreaWorld,
    EchoTo,
    FloodTo,
    Learned,
    Moves,
    Out,
    Owners,
    Reliable,
    Report,
    to_disturbance,
)
from netguide.patrol.area.simulate import RobotLoss, Schedule
from netguide.patrol.area.timeline import EPS
from netguide.runtime.wire.area import Disturbance

__all__ = [
    "AckTo",
    "AreaWorld",
    "EchoTo",
    "FloodTo",
    "Learned",
    "Moves",
    "Out",
    "Owners",
    "PatrolCore",
    "Report",
    "to_disturbance",
]


@dataclass
class _Flood:
    parent: int | None
    waiting: set[int] = field(default_factory=set)


class PatrolCore:
    """The patrol half of node ``node``: ``owner[v]`` is the node owning vertex ``v``,
    ``neighbours`` the node's 1-hop neighbours; ``clock`` times the cycle's work, ``wall``
    the retries of unacknowledged messages (``outbox``)."""

    def __init__(
        self,
        node: int,
        area: AreaWorld,
        *,
        owner: npt.NDArray[np.int32] | Sequence[int],
        neighbours: Sequence[int],
        clock: Callable[[], float] = time.perf_counter,
        wall: Callable[[], float] = time.monotonic,
        outbox: Outbox[Reliable] | None = None,
        owners: Owners | None = None,
    ) -> None:
        self.node = node
        self.area = area
        self.owner = owner
        self.neighbours = tuple(neighbours)
        #: the re-partition for the nodes out (docs/area-patrol.md, "Node faults")
        self.owners = owners
        self.down: frozenset[int] = frozenset()
        #: the cycle last ticked, and what this node detected in it
        self.ticked: int | None = None
        self.found: list[Disturbance] = []
        #: the time the last ticked cycle began at (None before the first)
        self.from_: float | None = None
        #: the order keys of every disturbance offered to the replica
        self.offered: set[int] = set()
        self.clock = clock
        self.schedule: Schedule | None = None
        self.k = 0
        self.prev: float | None = None
        self.alive: set[int] = set()
        self.ever_alive: set[int] = set()
        self.lost: set[int] = set()  # robots whose loss is known (offered)
        self.detected_events: set[int] = set()
        self.mine = [i for i, e in enumerate(area.events) if self._owner_of(e.at) == node]
        self.floods: dict[tuple[int, int], _Flood] = {}
        self.done: set[tuple[int, int]] = set()
        #: the cycle's report, held back until the node's own floods have echoed
        self.held: Report | None = None
        self.counts: dict[str, int] = {}
        self.wall = wall
        self.outbox: Outbox[Reliable] = outbox if outbox is not None else Outbox()
        #: the last cycle ticked
        self.cycle = 0
        #: neighbours whose liveliness token was seen, and those whose token went since
        self.seen: set[int] = set()
        self.dead: set[int] = set()
        #: (what, flood, neighbour) of every flood and echo received, for duplicates
        self.heard: set[tuple[str, tuple[int, int], int]] = set()
        self.learned: list[Learned] = []

    def count(self, what: str, n: int = 1) -> None:
        self.counts[what] = self.counts.get(what, 0) + n

    def _owner_of(self, cell: Cell) -> int:
        return int(self.owner[self.area.ids[cell]])

    # -- inputs ------------------------------------------------------------------------------

    def liveliness(self, robot: int, alive: bool) -> None:
        """Robot ``robot``'s liveliness token appeared (``alive``) or went."""
        if alive:
            self.alive.add(robot)
            self.ever_alive.add(robot)
        else:
            self.alive.discard(robot)

    def start(self, ready: Sequence[float]) -> None:
        """The transit is over: robot ``r`` reached its start point at ``ready[r]`` (once: a
        second start changes nothing)."""
        if self.schedule is not None:
            self.count("starts_repeated")
            return
        area = self.area
        self.k = len(ready)
        transit = [[(float(ready[r]), area.init.start_of(r).cell)] for r in range(self.k)]
        self.schedule = Schedule(area.grid, area.costs, area.cycle, area.init, transit=transit)

    def tick(
        self,
        cycle: int,
        now: float,
        down: frozenset[int] = frozenset(),
        gone: Sequence[int] = (),
    ) -> list[Out]:
        """Patrol cycle ``cycle`` ends at ``now``, the nodes ``down`` being out and the robots
        ``gone`` lost: moves for the robots on my cells, floods of what I detected, and my
        report once nothing of mine is still flooding. The same cycle again with more nodes
        out (a re-tick) adds only what the cells this node adopted need (docs/area-patrol.md,
        "Node faults")."""
        s = self.schedule
        if s is None:
            self.count("tick_before_start")
            return []
        for r in gone:  # the token went before this tick, whenever this node hears of it
            self.ever_alive.add(r)
            self.alive.discard(r)
        if self.node in down or self.node in self.down:
            # out for good: what it still owed is somebody else's now (a restarted node is a
            # new process)
            self.down = self.down | down
            self.held = None
            self.outbox.table.clear()
            self.count("ticks_while_out")
            return []
        retick = self.ticked == cycle
        if retick and not down > self.down:
            self.count("ticks_repeated")
            return []
        if not retick and self.ticked is not None and cycle < self.ticked:
            self.count("ticks_stale")
            return []
        began = self.clock()
        gained = self._adopt(down) if down != self.down else None
        self.cycle = cycle
        out: list[Out] = self._track(self._left(gained[1])) if gained else []
        if retick:
            if gained is not None:
                out += self._moves(s, cycle, self.from_, now, only=gained[0])
        else:
            self.found, self.from_ = [], self.prev
            s.advance(now)
            out += self._moves(s, cycle, self.from_, now)
        detected = self._detect(s, now)
        self.found += detected
        self.ticked = cycle
        live = self._live()
        for d in detected:
            self._offer(d)
            key = (self.node, d.order)
            self.floods[key] = _Flood(None, set(live))
            out += [FloodTo(nb, cycle, self.node, d, cycle) for nb in live]
            if not live:
                out += self._finish(key)
        self.prev = now
        self.held = Report(
            cycle,
            self._next_time(s, now),
            self._end_time(s),
            tuple(self.found),
            {},
            1000.0 * (self.clock() - began),
        )
        if not self._flooding():
            out += self.flush()
        return self._track(out)

    def flood(
        self, nb: int, cycle: int, origin: int, d: Disturbance, *, detected: int | None = None
    ) -> list[Out]:
        """Neighbour ``nb`` forwards, in ``cycle``, the disturbance ``origin`` detected in
        cycle ``detected`` (``cycle`` when not given)."""
        key = (origin, d.order)
        if self.schedule is None:  # not acknowledged: the sender tries again after the start
            self.count("flood_before_start")
            return []
        if nb in self.down or self.node in self.down:  # a node out speaks for no region
            self.count("dropped_from_out")
            return []
        ack: list[Out] = [AckTo(nb, "flood", origin, d.order, self.cycle)]
        if self._heard("flood", key, nb) or key in self.floods or key in self.done:
            # a neighbour that has it already: as good as its echo
            return ack + self._track(self._echoed(nb, key))
        try:
            self._offer(d)
        except ValueError:
            self.count("dropped_schema")
            return ack
        found = cycle if detected is None else detected
        self.learned.append((origin, d.order, found, self.cycle))
        waiting = set(self._live()) - {nb}
        self.floods[key] = _Flood(nb, waiting)
        sent = max(cycle, self.cycle)
        out: list[Out] = [FloodTo(other, sent, origin, d, found) for other in sorted(waiting)]
        if not waiting:
            out += self._finish(key)
        return ack + self._track(out)

    def echo(self, nb: int, origin: int, order: int) -> list[Out]:
        """Neighbour ``nb``'s subtree has the disturbance ``(origin, order)``."""
        key = (origin, order)
        self._heard("echo", key, nb)
        ack: list[Out] = [AckTo(nb, "echo", origin, order, self.cycle)]
        return ack + self._track(self._echoed(nb, key))

    def ack(self, nb: int, what: str, origin: int, order: int) -> list[Out]:
        """Neighbour ``nb`` acknowledged my ``what`` message of flood ``(origin, order)``."""
        if not self.outbox.acked((nb, what, origin, order)):
            self.count("acks_stale")
        return []

    def resend(self) -> list[Out]:
        """The floods and echoes whose acknowledgement is overdue, sent again in this cycle."""
        out: list[Out] = []
        for m in self.outbox.due(self.wall()):
            out.append(replace(m, cycle=max(m.cycle, self.cycle)))
            self.count("retransmissions")
        return out

    def next_resend(self) -> float | None:
        """When :meth:`resend` has something to send next (on the ``wall`` clock), or None."""
        return self.outbox.next_due()

    def peer(self, nb: int, alive: bool) -> list[Out]:
        """Neighbour node ``nb``'s liveliness token appeared (``alive``) or went: a neighbour
        seen alive and then gone is dead, so nothing is sent to it or waited for from it."""
        if nb not in self.neighbours:
            return []
        if alive:
            self.seen.add(nb)
            self.dead.discard(nb)
            return []
        if nb not in self.seen or nb in self.dead:
            return []
        self.dead.add(nb)
        self.count("peers_dead")
        self.count("unacked_to_dead", self.outbox.forget(nb))
        out: list[Out] = []
        for key in sorted(self.floods):
            out += self._echoed(nb, key)
        return self._track(out)

    @property
    def holding(self) -> bool:
        """Whether a report waits for echoes."""
        return self.held is not None

    def flush(self) -> list[Out]:
        """The held report, now (its echoes came back, or the shell stopped waiting)."""
        held = self.held
        if held is None:
            return []
        self.held = None
        learned, self.learned = tuple(self.learned), []
        return [replace(held, counts=dict(self.counts), learned=learned)]

    # -- the patrol --------------------------------------------------------------------------

    def _moves(
        self,
        s: Schedule,
        cycle: int,
        prev: float | None,
        now: float,
        *,
        only: frozenset[int] | None = None,
    ) -> list[Out]:
        """Moves of ``cycle`` (from ``prev`` to ``now``) for the robots on my cells (``only``:
        on these vertices)."""
        out: list[Out] = []
        for r in range(self.k):
            if not s.working(r):
                continue
            # where the moves sent so far left it: an arrival within EPS of ``prev`` was sent
            # in the cycle before (``arrivals`` takes ``(prev + EPS, now + EPS]``)
            here = s.cell_at(r, prev + EPS if prev is not None else now)
            if here is None or self._owner_of(here) != self.node:
                continue
            if only is not None and self.area.ids[here] not in only:
                continue
            arrivals = s.arrivals(r, prev, now) if prev is not None else []
            ids = self.area.ids
            out.append(Moves(r, cycle, tuple((t, ids[c]) for t, c in arrivals)))
            self.count("itineraries")
        return out

    def _detect(self, s: Schedule, now: float) -> list[Disturbance]:
        out: list[Disturbance] = []
        for i in self.mine:
            e = self.area.events[i]
            if i in self.offered:  # flooded by its owner before it went out
                continue
            if i not in self.detected_events and s.t0 + e.time <= now + EPS:
                self.detected_events.add(i)
                out.append(
                    Disturbance(
                        what="event",
                        order=i,
                        time=e.time,
                        cell=[e.at[0], e.at[1]],
                        handle=e.handle,
                        deadline=e.deadline,
                    )
                )
        for r in range(self.k):
            if r in self.lost or r in self.alive or r not in self.ever_alive:
                continue
            if not s.working(r):
                continue
            here = s.cell_at(r, now)
            if here is None or self._owner_of(here) != self.node:
                continue
            order = self.area.loss_order[r]
            out.append(Disturbance(what="loss", order=order, time=now - s.t0, robot=r))
        return out

    def _next_time(self, s: Schedule, now: float) -> float:
        nxt = now + self.area.tick
        for i in self.mine:
            if i not in self.detected_events:
                nxt = min(nxt, max(now, s.t0 + self.area.events[i].time))
        due = s.due()
        if due is not None and due > now + EPS:
            nxt = min(nxt, due)
        return nxt

    def _end_time(self, s: Schedule) -> float:
        """When the run ends as far as this node knows: ``laps`` cycles after the last
        disturbance settled, and at least that long after each event it has yet to see."""
        end = s.end_time(self.area.laps)
        tail = self.area.laps * self.area.cycle.length
        for i in self.mine:
            if i not in self.detected_events:
                end = max(end, s.t0 + self.area.events[i].time + tail)
        return end

    def _offer(self, d: Disturbance) -> None:
        """Offer ``d`` to the replica once, whatever the copies, origins and their order."""
        if self.schedule is None or d.order in self.offered:
            return
        what = to_disturbance(d)
        if isinstance(what, RobotLoss):
            self.lost.add(what.robot)
        self.schedule.offer(what, d.order)
        self.offered.add(d.order)
        self.count("disturbances")

    # -- node faults -------------------------------------------------------------------------

    def catch_up(
        self,
        ready: Sequence[float],
        disturbances: Sequence[Disturbance],
        *,
        cycle: int,
        prev: float,
    ) -> None:
        """Restarted after cycle ``cycle`` (ticked at ``prev``): start, and offer the replica
        every disturbance detected so far, so the next tick finds the schedule of the others."""
        self.start(ready)
        for d in sorted(disturbances, key=lambda d: d.order):
            self._offer(d)
            if d.what == "event":
                self.detected_events.add(d.order)
        self.prev, self.ticked, self.cycle = prev, cycle, cycle
        self.count("caught_up", len(disturbances))

    def _adopt(self, down: frozenset[int]) -> tuple[frozenset[int], list[int]]:
        """Take the owners and neighbours of the re-partition for ``down``: the vertices this
        node gained, and the neighbours that went out (those back are live again)."""
        if self.owners is None:
            raise ValueError(
                f"nodes {sorted(down)} are out, and node {self.node} has no re-partition"
            )
        owner, neighbours = self.owners(down)
        old = self.owner
        gained = frozenset(
            v for v in range(len(owner)) if int(owner[v]) == self.node and int(old[v]) != self.node
        )
        left = [nb for nb in self.neighbours if nb in down]
        self.dead -= self.down - down
        self.owner, self.neighbours, self.down = owner, tuple(neighbours), down
        self.mine = [i for i, e in enumerate(self.area.events) if self._owner_of(e.at) == self.node]
        self.count("vertices_adopted", len(gained))
        return gained, left

    def _left(self, gone: list[int]) -> list[Out]:
        """The neighbours ``gone`` are out: nothing more to them, no echo awaited from them."""
        out: list[Out] = []
        for nb in gone:
            self.count("unacked_to_dead", self.outbox.forget(nb))
            self.dead.add(nb)
            for key in sorted(self.floods):
                out += self._echoed(nb, key)
        return out

    # -- the echo algorithm ------------------------------------------------------------------

    def _flooding(self) -> bool:
        """Whether a disturbance this node detected is still spreading: each report waits
        for it (up to the shell's bound), so the cycles after a cut stay cut short."""
        return any(f.parent is None for f in self.floods.values())

    def _live(self) -> list[int]:
        return [nb for nb in self.neighbours if nb not in self.dead]

    def _heard(self, what: str, key: tuple[int, int], nb: int) -> bool:
        """Record that ``nb``'s ``what`` of flood ``key`` arrived; whether it had before."""
        if (what, key, nb) in self.heard:
            self.count("duplicates")
            return True
        self.heard.add((what, key, nb))
        return False

    def _echoed(self, nb: int, key: tuple[int, int]) -> list[Out]:
        """``nb`` has flood ``key`` (its echo, its own flood, or it died)."""
        f = self.floods.get(key)
        if f is None or nb not in f.waiting:
            return []
        f.waiting.discard(nb)
        return self._finish(key) if not f.waiting else []

    def _track(self, outs: list[Out]) -> list[Out]:
        """Record every flood and echo of ``outs`` for retries; nothing goes to a dead peer."""
        now = self.wall()
        kept: list[Out] = []
        for o in outs:
            if isinstance(o, FloodTo | EchoTo):
                if o.dst in self.dead:
                    continue
                what = "flood" if isinstance(o, FloodTo) else "echo"
                order = o.disturbance.order if isinstance(o, FloodTo) else o.order
                self.outbox.sent((o.dst, what, o.origin, order), o, now)
            kept.append(o)
        return kept

    def _finish(self, key: tuple[int, int]) -> list[Out]:
        f = self.floods.pop(key)
        self.done.add(key)
        if f.parent is not None:
            return [EchoTo(f.parent, key[0], key[1], self.cycle)]
        if self.held is not None and not self._flooding():
            return self.flush()
        return []
