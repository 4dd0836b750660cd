"""Node failover (navigate.md "Node failover"): the deterministic re-partition of a dead node's
vertices among the survivors, and the detection of dead nodes by missed heartbeats.

The partition is a function of the set of dead nodes alone, computed from the shared roadmap
and base network, so every survivor (and every robot) computes the same owners without asking
anybody. A dead node's vertices go to the surviving regions by a breadth-first growth over the
roadmap's edges from all surviving regions at once, one hop per round: a vertex joins the
region that reaches it first, ties to the lower node id. So each vertex goes to a survivor
that borders the dead region (a neighbour of the dead node, or one across another dead
region), every adopter's share is joined to its own region by roadmap edges, and the
adopter's region stays connected when it was. Vertices no survivor reaches (a dead region
cut off from every survivor) go to the survivor nearest by Euclidean distance.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from netguide.nodes.network import SensorNetwork
from netguide.nodes.protocol import Report, Status
from netguide.nodes.roadmap import Roadmap
from netguide.runtime.faults import FlapFault
from netguide.runtime.keys import token_of
from netguide.runtime.transport import LivelinessEvent

#: cycles a node may go unheard before it is taken as dead: by its heartbeats in
#: ``netguide simulate``, by its messages once its token is gone (navigate.md "Node failover")
HEARTBEAT_BOUND = 2


class NoSurvivor(ValueError):
    """Every node of the network is dead: nobody can adopt anything."""


def repartition(roadmap: Roadmap, base: SensorNetwork, dead: Iterable[int]) -> SensorNetwork:
    """The network with the nodes ``dead`` owning nothing and their vertices adopted."""
    gone = frozenset(int(d) for d in dead)
    if not gone:
        return base
    alive = [n for n in range(base.m) if n not in gone]
    if not alive:
        raise NoSurvivor("every sensor node is dead")
    owner = np.asarray(base.owner, dtype=np.int32).copy()
    orphan = {v for v in range(roadmap.n) if int(owner[v]) in gone}
    frontier = sorted(v for v in range(roadmap.n) if v not in orphan)
    while orphan and frontier:
        claims: dict[int, int] = {}
        for u in frontier:
            for w in (*roadmap.succ[u], *roadmap.pred[u]):
                if w in orphan:
                    n = int(owner[u])
                    claims[w] = min(claims.get(w, n), n)
        for w, n in claims.items():
            owner[w] = n
            orphan.discard(w)
        frontier = sorted(claims)
    if orphan:
        pos = base.positions[alive]
        for v in sorted(orphan):
            d2 = ((pos - roadmap.xy[v]) ** 2).sum(axis=1)
            owner[v] = alive[int(np.argmin(d2))]
    return SensorNetwork.from_owner(roadmap, base.positions, owner)


def single_failures(roadmap: Roadmap, base: SensorNetwork) -> dict[int, SensorNetwork]:
    """The re-partition for each single-node failure, precomputed as the partition is."""
    if base.m < 2:
        return {}
    return {n: repartition(roadmap, base, {n}) for n in range(base.m)}


@dataclass
class Partitions:
    """The live partition for a set of dead nodes: with ``precompute`` every single failure's
    at once, others computed on first use (the same function, so the same result everywhere;
    a process shell computes on first use: 25 nodes on the dense grid take about 0.6 s)."""

    roadmap: Roadmap
    base: SensorNetwork
    precompute: bool = True
    cache: dict[frozenset[int], SensorNetwork] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.cache[frozenset()] = self.base
        if self.precompute:
            for n, net in single_failures(self.roadmap, self.base).items():
                self.cache[frozenset({n})] = net

    def borders(self, me: int, node: int, dead: Iterable[int]) -> bool:
        """Whether ``node`` is a neighbour of ``me`` in the partition without ``dead`` (the two
        of them alive)."""
        return node in self.of(frozenset(dead) - {me, node}).neighbours[me]

    def of(self, dead: Iterable[int]) -> SensorNetwork:
        key = frozenset(dead)
        net = self.cache.get(key)
        if net is None:
            net = self.cache[key] = repartition(self.roadmap, self.base, key)
        return net


def exposed(parts: Partitions, me: int, before: Iterable[int], now: Iterable[int]) -> set[int]:
    """The vertices of node ``me`` that a node it takes as alive again (dead in ``before``,
    not in ``now``) may have adopted meanwhile: had it taken ``me`` as dead, with the others
    as ``me`` saw them, or with ``me`` alone (a liveliness flap both ways: navigate.md "Node
    failover"). They go dark until the returning node's info names what it left there."""
    was, dead = frozenset(before), frozenset(now)
    back = was - dead - {me}
    if not back:
        return set()
    mine = set(parts.of(dead - {me}).vertices[me])
    out: set[int] = set()
    for r in sorted(back):
        for view in ((was - {r}) | {me}, frozenset({me})):
            out |= mine & set(parts.of(view).vertices[r])
    return out


@dataclass
class Heartbeats:
    """Which nodes are dead at a cycle: liveliness lost, or no heartbeat for more than
    ``bound`` cycles. A node is back from the cycle after the one it was heard in again."""

    nodes: int
    bound: int = 2
    last: dict[int, int] = field(default_factory=dict)
    lost: set[int] = field(default_factory=set)

    def heard(self, node: int, cycle: int) -> None:
        """A heartbeat of ``node`` for ``cycle``."""
        if cycle > self.last.get(node, -1):
            self.last[node] = cycle
        self.lost.discard(node)

    def liveliness_lost(self, node: int) -> None:
        self.lost.add(node)

    def dead_at(self, cycle: int, *, tokens: bool = True) -> frozenset[int]:
        """The nodes taken as dead for planning ``cycle``; without ``tokens`` (the evidence
        rule: a gone token alone is no death) only those silent for more than ``bound``."""
        out = set(self.lost) if tokens else set()
        for n in range(self.nodes):
            if cycle - self.last.get(n, -1) > self.bound:
                out.add(n)
        return frozenset(out)


def changed_owners(old: SensorNetwork, new: SensorNetwork) -> Mapping[int, tuple[int, int]]:
    """Vertex -> (old owner, new owner) for every vertex whose owner changed."""
    diff = np.nonzero(np.asarray(old.owner) != np.asarray(new.owner))[0]
    return {int(v): (int(old.owner[v]), int(new.owner[v])) for v in diff}


@dataclass
class Sightings:
    """Where a node last saw each robot, and where it may have gone since (navigate.md "Node
    failover"): the suspects of a region it adopts, and the robots it tells the new owner of
    vertices that changed hands."""

    #: robot -> its last seen vertex and every vertex it was sent to since
    where: dict[int, set[int]] = field(default_factory=dict)
    #: robot -> a vertex that changed hands where it may stand, and the first cycle this
    #: node planned without it, told in every info until seen
    handed: dict[int, tuple[int, int]] = field(default_factory=dict)

    def seen(self, robot: int, vertex: int) -> None:
        self.where[robot] = {vertex}
        self.handed.pop(robot, None)

    def gone(self, robot: int) -> None:
        """``robot`` leaves the roadmap (an exit at its goal): it stands nowhere."""
        self.where.pop(robot, None)
        self.handed.pop(robot, None)

    def sent(self, robot: int, vertices: Iterable[int | None]) -> None:
        """``robot`` may have been sent to ``vertices`` (a selection, an action)."""
        self.where.setdefault(robot, set()).update(v for v in vertices if v is not None)

    def suspects(self, gained: set[int]) -> set[int]:
        """The robots that may stand on the vertices ``gained``."""
        return {rid for rid, vs in self.where.items() if vs & gained}

    def hand_over(self, moved: set[int], since: int) -> None:
        """Vertices ``moved`` changed hands to other nodes from cycle ``since`` on: tell their
        new owners who may be there (what this node knows of them is older than ``since``)."""
        for rid, vs in sorted(self.where.items()):
            there = vs & moved
            if there:
                self.handed[rid] = (min(there), since)

    def reports(self) -> tuple[Report, ...]:
        """The handed robots as reports (status ``handed``, ``queued_since`` the cycle the
        knowledge is older than) placed on those vertices: only their new owner takes them, as
        suspects of its dark vertices."""
        return tuple(
            Report(rid, v, None, v, v, Status.HANDED, queued_since=since)
            for rid, (v, since) in sorted(self.handed.items())
        )


#: ``(node, others) -> bool``: whether ``node`` borders the observer in the partition without
#: the nodes ``others``
Adjacency = Callable[[int, frozenset[int]], bool]


class LiveNodes:
    """The nodes a process takes as dead (runtime.md "Failover"; navigate.md "Node failover",
    "Liveliness flaps"): a node whose liveliness token is gone *and* that has not been heard
    from for more than ``bound`` cycles. A token goes when it was seen and vanished, until a
    token of the node is back (a restart), or while a liveliness flap of the config hides it
    from this process (``me``). *Heard from* is any message of the node that reached this
    process (:meth:`heard`, called from the transport's threads), one screened out as from a
    non-neighbour included: a node whose messages still come is alive, whatever its token
    says, so no survivor adopts the vertices of a node that may still grant moves on them
    because its token flapped. ``evidence=False`` (tests only) takes a gone token alone as a
    death, to show what the rule prevents.

    ``certified``: a death needs, on top, the supervisor's certificate (:meth:`certify`, the
    orchestrator's ``ctl/down``): the node's process was stopped for sure, killed and seen to
    exit or paused. Its withdrawal (resumed, restarted) makes no dead node alive by itself:
    that takes its token or a message, as before, when it can answer again. No detector that only watches can tell a network partition that cuts the
    tokens and the messages from a death; the supervisor does not watch, it stopped the
    process. So a live node is never taken for dead, and no two nodes grant moves on one
    vertex (navigate.md "Death certificates"). The partition to plan or report on is
    ``Partitions.of(self.dead)``."""

    def __init__(
        self,
        sink: queue.Queue[LivelinessEvent],
        *,
        me: str = "",
        flaps: Sequence[FlapFault] = (),
        bound: int = HEARTBEAT_BOUND,
        evidence: bool = True,
        certified: bool = False,
    ) -> None:
        self.sink = sink
        self.certified = certified
        #: the nodes the supervisor certified as stopped, as of cycle ``_down_at``
        self.down: frozenset[int] = frozenset()
        self._down_at = -1
        #: the last cycle taken (-1: none yet)
        self._now = -1
        self.me = me
        self.flaps = tuple(f for f in flaps if f.observed_by(me))
        self.bound = bound
        self.evidence = evidence
        self.seen: set[int] = set()
        #: nodes whose token was seen and is gone
        self.gone: set[int] = set()
        #: node -> the latest cycle of a message of it that reached this process
        self.last: dict[int, int] = {}
        self._lock = threading.Lock()
        self.dead: frozenset[int] = frozenset()
        #: nodes whose token went and came back while not taken as dead (restarted, maybe):
        #: the caller takes them (:meth:`take_returned`)
        self.returned: set[int] = set()
        #: ``(node, cycle)``: a flap hid that node's token from this process in that cycle
        self._flapped_at: set[tuple[int, int]] = set()
        #: gone node -> the first cycle it bordered this node (of the current stretch)
        self._bordering: dict[int, int] = {}

    def heard(self, node: int, cycle: int) -> None:
        """A message of ``node`` of ``cycle`` reached this process (any thread)."""
        with self._lock:
            if cycle > self.last.get(node, -1):
                self.last[node] = cycle

    def certify(self, nodes: Iterable[int], cycle: int) -> None:
        """The supervisor's word (any thread): ``nodes`` were stopped for sure as of ``cycle``
        (the whole set; an older word than the one held is ignored, and so is one dated more
        than two cycles past the last this process planned, which would shadow the real ones
        if kept)."""
        with self._lock:
            if self._now >= 0 and cycle > self._now + 2:
                return  # from a cycle this process cannot have reached: not the supervisor's
            if cycle >= self._down_at:
                self._down_at = cycle
                self.down = frozenset(nodes)

    def current(self, node: int, cycle: int) -> bool:
        """Whether this process holds, for ``cycle`` itself, the supervisor's word that
        ``node`` is down (always, without certificates): only then may it grant moves on the
        vertices it adopted from ``node`` in that cycle (navigate.md "Death certificates")."""
        if not self.certified:
            return True
        with self._lock:
            return node in self.down and self._down_at >= cycle

    def take(self, cycle: int, adjacent: Adjacency | None = None) -> bool:
        """Take the liveliness changes that came, and the nodes dead for planning ``cycle``;
        whether the dead set changed. ``adjacent(n, others)``: whether node ``n`` borders this
        process's node in the partition without ``others`` (a node only hears its neighbours,
        so its silence counts only from the cycle it became one: a node that never borders it
        is taken as dead on its token alone, since nothing of it can come to this node)."""
        with self._lock:
            self._now = max(self._now, cycle)
        while True:
            try:
                ev = self.sink.get_nowait()
            except queue.Empty:
                break
            n = token_of(ev.key, "node")
            if n is None:
                continue
            if ev.alive:
                self.seen.add(n)
                if n in self.gone and n not in self.dead:
                    self.returned.add(n)  # a restart, unless its token just flapped
                self.gone.discard(n)
            elif n in self.seen:
                self.gone.add(n)
        gone = set(self.gone)
        for f in self.flaps:
            if f.hides(self.me, cycle):
                gone.add(f.node)
                self._flapped_at.add((f.node, cycle))
        if self.certified:  # a new death needs the certificate; a withdrawal alone is no
            # return (the node may not answer yet): a dead node stays dead until a token or a
            # message of it comes
            with self._lock:
                gone = {n for n in gone if n in self.down or n in self.dead}
        if self.evidence:
            gone = self._silent(gone, cycle, adjacent)
        dead = frozenset(gone)
        changed = dead != self.dead
        self.dead = dead
        return changed

    def _silent(self, gone: set[int], cycle: int, adjacent: Adjacency | None) -> set[int]:
        """Of the nodes whose token is gone, those silent for more than ``bound`` cycles (for
        a neighbour: since it became one)."""
        if adjacent is not None:
            for n in sorted(self.seen | gone):
                if adjacent(n, frozenset(gone - {n})):
                    self._bordering.setdefault(n, cycle)
                else:
                    self._bordering.pop(n, None)
        out: set[int] = set()
        for n in sorted(gone):
            with self._lock:
                quiet = self.last.get(n, -1)
            if adjacent is not None:
                since = self._bordering.get(n)
                if since is None:  # no neighbour of this node: nothing of it can come here
                    out.add(n)
                    continue
                quiet = max(quiet, since - 1)
            if cycle - quiet > self.bound:
                out.add(n)
        return out

    @property
    def flapped(self) -> int:
        """How many times a flap hid a token from this process, a node and a cycle each
        (``faults.flap``)."""
        return len(self._flapped_at)

    def take_returned(self) -> set[int]:
        """The nodes whose token went and came back, since the last call, while this process
        did not take them as dead."""
        out, self.returned = self.returned - self.dead, set()
        return out
