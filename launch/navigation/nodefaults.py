"""Node process faults in the one-process engine (navigate.md "Node failover"): ``kill``,
``pause`` and ``restart`` of ``node/<id>`` at cycle starts, as the orchestrator of ``netguide
run`` applies them (``runtime.faults.process_actions``), and the survivors' detection.

A killed or paused node is not called. The survivors see a kill through its liveliness token,
at the end of the cycle it died in, and a pause through its missing heartbeats: a node not heard
for more than ``bound`` cycles is taken as dead. From the next cycle on they plan on the
re-partition without it (:class:`~netguide.nodes.failover.Partitions`). A node that comes back
(restarted, or resumed after a pause) has lost track: it sits its first cycle out (it only
sends its heartbeat), forgets what it knew, and is back in the partition from the next cycle,
its region dark until its robots report.
"""

from __future__ import annotations

import queue
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from netguide.nodes.failover import HEARTBEAT_BOUND, Adjacency, Heartbeats, LiveNodes
from netguide.runtime.faults import (
    FaultSpec,
    FlapFault,
    KillFault,
    PauseFault,
    RestartFault,
    flaps_of,
    process_actions,
)


def node_of(target: str) -> int | None:
    """The node id of ``node/<id>``; ``None`` for another process."""
    role, _, ident = target.partition("/")
    return int(ident) if role == "node" and ident.isdigit() else None


@dataclass
class Failure:
    """One node's outage: the cycle it died, the cycle its region was adopted, the cycle it
    took its region back (``None``: not yet)."""

    node: int
    kind: str
    died: int
    adopted: int | None = None
    back: int | None = None

    def summary(self) -> dict[str, Any]:
        return {
            "node": self.node,
            "kind": self.kind,
            "died": self.died,
            "adopted": self.adopted,
            "cycles_to_adopt": None if self.adopted is None else self.adopted - self.died,
            "back": self.back,
        }


@dataclass
class NodeFaults:
    """The schedule of node faults and what the survivors know of it, cycle by cycle."""

    specs: Sequence[KillFault | PauseFault | RestartFault]
    nodes: int
    bound: int = HEARTBEAT_BOUND
    #: liveliness flaps: observers that miss a running node's token for a window
    flaps: Sequence[FlapFault] = ()
    #: the evidence-of-life rule (off only in tests): a gone token alone is no death
    evidence: bool = True
    #: the death certificates (off only in tests): only a node killed or paused can be dead
    certified: bool = True
    down: set[int] = field(default_factory=set)
    #: nodes that came back and sit out the current cycle
    rejoining: set[int] = field(default_factory=set)
    #: of those, the nodes back from a pause (not killed: their memory is kept)
    resumed: set[int] = field(default_factory=set)
    failures: list[Failure] = field(default_factory=list)
    applied: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.beats = Heartbeats(self.nodes, self.bound)
        for i, f in enumerate(self.specs):
            n = node_of(f.target)
            if n is None:
                raise ValueError(
                    f"faults[{i}]: {f.kind} of {f.target!r}: simulate applies pause and restart "
                    "to nodes only (node/<id>); a kill to nodes and robots"
                )
            if n >= self.nodes:
                raise ValueError(
                    f"faults[{i}]: {f.kind} of {f.target!r}: there are {self.nodes} nodes "
                    f"(node/0 to node/{self.nodes - 1})"
                )
        for i, fl in enumerate(self.flaps):
            if fl.node >= self.nodes:
                raise ValueError(
                    f"faults[{i}]: flap of {fl.target!r}: there are {self.nodes} nodes "
                    f"(node/0 to node/{self.nodes - 1})"
                )
        self.dead: frozenset[int] = frozenset()
        #: each observer's failure detector (``node/<id>``, ``robot/<id>``), made on first use
        self.watchers: dict[str, LiveNodes] = {}
        #: node -> the last cycle its ping went out (every robot hears it)
        self.pings: dict[int, int] = {}
        #: killed this cycle: the survivors see the token go at its end
        self.unseen: set[int] = set()
        #: killed (a resume does not bring these back, a restart does)
        self.killed: set[int] = set()

    @classmethod
    def of(
        cls,
        specs: Sequence[FaultSpec],
        nodes: int,
        *,
        evidence: bool = True,
        certified: bool = True,
    ) -> NodeFaults | None:
        own = [
            f
            for f in specs
            if isinstance(f, PauseFault | RestartFault)
            or (isinstance(f, KillFault) and not f.target.startswith("robot/"))
        ]
        flaps = flaps_of(specs)
        if not own and not flaps:
            return None
        return cls(own, nodes, flaps=flaps, evidence=evidence, certified=certified)

    def _watcher(self, observer: str) -> LiveNodes:
        """``observer``'s view of the tokens (the flaps it misses) and of who it heard: the
        failure detector of ``run`` (:class:`LiveNodes`), fed by the engine."""
        w = self.watchers.get(observer)
        if w is None:
            w = LiveNodes(
                queue.Queue(),
                me=observer,
                flaps=self.flaps,
                bound=self.bound,
                evidence=self.evidence,
                certified=self.certified,
            )
            w.seen = set(range(self.nodes))
            if observer.startswith("robot/"):
                w.last = dict(self.pings)
            self.watchers[observer] = w
        return w

    def hear(self, observer: str, node: int, cycle: int) -> None:
        """A message of ``node`` of ``cycle`` reached ``observer`` (``node/<id>``; ``robot``
        for the robots, which hear the nodes' pings)."""
        if observer != "robot":
            self._watcher(observer).heard(node, cycle)
            return
        self.pings[node] = max(self.pings.get(node, -1), cycle)
        for name, w in self.watchers.items():
            if name.startswith("robot/"):
                w.heard(node, cycle)

    def flapped(self, observer: str, cycle: int) -> bool:
        """Whether a flap hides a token from ``observer`` at ``cycle``."""
        return any(f.hides(observer, cycle) for f in self.flaps)

    def view(self, observer: str, cycle: int, adjacent: Adjacency | None = None) -> frozenset[int]:
        """The nodes ``observer`` takes as dead for planning ``cycle`` (navigate.md "Node
        failover", "Liveliness flaps"): those every process takes as dead, and those a flap
        hides the token of from it that it has not heard from for more than ``bound`` cycles
        (:meth:`LiveNodes.take`; without the evidence rule: at once), if they are down (the
        death certificates: killed or paused; without them: any)."""
        if not self.flaps:
            return self.dead
        w = self._watcher(observer)
        w.certify(self.down, cycle)  # the orchestrator's ctl/down of run
        w.take(cycle, adjacent)
        return self.dead | w.dead

    def counts(self) -> dict[str, int]:
        """The faults applied, by kind: the node faults, and the tokens the flaps hid (one for
        each observer, node and cycle)."""
        flapped = sum(w.flapped for w in self.watchers.values())
        return {**self.applied, **({"flap": flapped} if flapped else {})}

    def begin(self, cycle: int) -> set[int]:
        """Apply the faults of ``cycle``; return the nodes that come back (``resumed``: those
        back from a pause, with their memory; the others restart with none)."""
        fresh: set[int] = set()
        self.rejoining = set()
        self.resumed = set()
        for what, target in process_actions(self.specs, cycle):
            n = node_of(target)
            if n is None:
                continue
            self.applied[what] = self.applied.get(what, 0) + 1
            if what in ("kill", "pause"):
                if n in self.rejoining:  # back and out again in one cycle: the same outage
                    self.rejoining.discard(n)
                    self.resumed.discard(n)
                    fresh.discard(n)
                    self.down.add(n)
                elif n not in self.down:
                    self.down.add(n)
                    self.failures.append(Failure(n, what, cycle))
                if what == "kill":
                    self.unseen.add(n)
                    self.killed.add(n)
            elif n in self.down and (what == "restart" or n not in self.killed):
                if n not in self.killed:
                    self.resumed.add(n)
                self.down.discard(n)
                self.killed.discard(n)
                self.rejoining.add(n)
                fresh.add(n)
        self.dead = self.beats.dead_at(cycle, tokens=not self.evidence)
        for f in self.failures:
            if f.adopted is None and f.node in self.dead:
                f.adopted = cycle
            if f.back is None and f.adopted is not None and self.planning(f.node):
                f.back = cycle
        return fresh

    def was_adopted(self, node: int) -> bool:
        """Whether ``node``'s last outage was noticed and its region adopted."""
        last = [f for f in self.failures if f.node == node]
        return bool(last) and last[-1].adopted is not None

    def planning(self, node: int) -> bool:
        """Whether ``node`` plans this cycle (running, back in, and not taken as dead)."""
        return node not in self.down and node not in self.rejoining and node not in self.dead

    def end(self, cycle: int) -> None:
        """The end of ``cycle``: every running node sent its heartbeat; the tokens of the
        nodes killed in it are gone."""
        for n in sorted(self.unseen):
            self.beats.liveliness_lost(n)
        self.unseen = set()
        for n in range(self.nodes):
            if n not in self.down:
                self.beats.heard(n, cycle)

    def summary(self) -> list[dict[str, Any]]:
        return [f.summary() for f in self.failures]


@dataclass
class OutageLog:
    """The node outages of a ``netguide run`` as the orchestrator sees them: the cycle of the
    fault, the first cycle a survivor planned without the node (its metrics count a dead
    node), and after a restart or resume the first cycle no node counts one."""

    failures: list[Failure] = field(default_factory=list)
    returned: dict[int, int] = field(default_factory=dict)

    def fault(self, what: str, target: str, cycle: int) -> None:
        n = node_of(target)
        if n is None:
            return
        if what in ("kill", "pause"):
            if not any(f.node == n and n not in self.returned for f in self.failures):
                self.returned.pop(n, None)
                self.failures.append(Failure(n, what, cycle))
        else:
            self.returned[n] = cycle

    def observe(self, cycle: int, dead_counts: Sequence[int]) -> None:
        """The survivors' metrics of ``cycle``: how many dead nodes each planned without."""
        most = max(dead_counts, default=0)
        for f in self.failures:
            if f.adopted is None and cycle >= f.died and most >= 1:
                f.adopted = cycle
            back = self.returned.get(f.node)
            if f.back is None and back is not None and cycle >= back and most == 0:
                f.back = cycle

    def summary(self) -> list[dict[str, Any]]:
        return [f.summary() for f in self.failures]
