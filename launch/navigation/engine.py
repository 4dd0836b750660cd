"""The planning cycle of a whole sensor network in one process (``netguide simulate``).

:class:`InProcessNetwork` runs every node's :class:`~netguide.nodes.planner.NodePlanner`
phase by phase and hands each node exactly the messages its neighbours addressed to it, as the
runtime does over Zenoh when nothing is lost or late. It counts messages and their msgpack
sizes per phase, so the figures compare with a real deployment's. With link faults
(:class:`~netguide.launch.navigation.linkfaults.SimFaults`) a message lost or late for its
phase is not handed over (navigate.md "Fault simulation"). With node faults
(:class:`~netguide.launch.navigation.nodefaults.NodeFaults`) a killed or paused node is not
called and the survivors plan on the re-partition without it (navigate.md "Node failover").
"""

from __future__ import annotations

import dataclasses
import enum
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

import msgpack

from netguide.launch.navigation.linkfaults import SimFaults
from netguide.launch.navigation.nodefaults import NodeFaults
from netguide.nodes.failover import Partitions, exposed
from netguide.nodes.network import SensorNetwork
from netguide.nodes.planner import NodePlanner, PlannerParams
from netguide.nodes.protocol import (
    PHASES,
    Action,
    Confirm,
    NodeCycleStats,
    Report,
    Status,
    copies,
)
from netguide.nodes.roadmap import Roadmap
from netguide.robots.state import RobotState

T = TypeVar("T")


_ATOMS = (int, float, str, bool, bytes, type(None))
#: dataclass type -> its field names (``dataclasses.fields`` is slow to call per value)
_FIELDS: dict[type, tuple[str, ...]] = {}


def _field_names(cls: type) -> tuple[str, ...] | None:
    names = _FIELDS.get(cls)
    if names is None:
        if not dataclasses.is_dataclass(cls):
            return None
        names = tuple(f.name for f in dataclasses.fields(cls))
        _FIELDS[cls] = names
    return names


def to_plain(obj: Any) -> Any:
    """A msgpack-able image of a protocol value (dataclasses as lists of their fields; bytes,
    the packed max-plus batches, as msgpack bin)."""
    if isinstance(obj, _ATOMS):
        return obj
    if isinstance(obj, tuple | list):
        if obj and isinstance(obj[0], int | float):
            return obj
        return [to_plain(x) for x in obj]
    names = None if isinstance(obj, type) else _field_names(type(obj))
    if names is not None:
        return [to_plain(getattr(obj, n)) for n in names]
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, dict):
        return [[to_plain(k), to_plain(v)] for k, v in obj.items()]
    return obj


def _packed_size(msg: Any, sizes: dict[int, int]) -> int:
    """The msgpack size of ``msg``; ``sizes`` (by ``id``) remembers the values of one node's
    output, which hands the same object to every neighbour (info, candidates, selections)."""
    n = sizes.get(id(msg))
    if n is None:
        n = sizes[id(msg)] = len(msgpack.packb(to_plain(msg)))
    return n


@dataclasses.dataclass
class CycleRecord(NodeCycleStats):
    """What one planning cycle cost: wall time per phase (ms, summed over nodes in one
    process), messages and bytes per phase, and the nodes' measures taken together (max-plus
    iterations: the most; converged, settled: all; counts: their sum)."""

    planning_ms: float = 0.0
    phase_ms: dict[str, float] = dataclasses.field(
        default_factory=lambda: dict.fromkeys(PHASES, 0.0)
    )
    messages: dict[str, int] = dataclasses.field(default_factory=lambda: dict.fromkeys(PHASES, 0))
    bytes: dict[str, int] = dataclasses.field(default_factory=lambda: dict.fromkeys(PHASES, 0))
    deadline_misses: int = 0

    def add(self, st: NodeCycleStats) -> None:
        """Take one node's measures of this cycle into the record."""
        self.iterations = max(self.iterations, st.iterations)
        self.converged = self.converged and st.converged
        self.settled = self.settled and st.settled
        self.enforcements += st.enforcements
        self.accelerations += st.accelerations
        self.candidates += st.candidates
        self.edges += st.edges


class InProcessNetwork:
    """Every node of ``network`` in one process; ``faults`` applies link faults, ``failsafe``
    (off only in tests) is the planners' fail-safe rule."""

    def __init__(
        self,
        roadmap: Roadmap,
        network: SensorNetwork,
        params: PlannerParams,
        count_bytes: bool = True,
        *,
        faults: SimFaults | None = None,
        node_faults: NodeFaults | None = None,
        failsafe: bool = True,
        flapsafe: bool = True,
    ) -> None:
        self.roadmap = roadmap
        self.network = network
        self.params = params
        self.count_bytes = count_bytes
        self.faults = faults
        self.failsafe = failsafe
        #: the failover rules against liveliness flaps (off only in tests): with
        #: ``node_faults``' evidence rule, the darkening of exposed vertices on a return
        self.flapsafe = flapsafe
        self.node_faults = node_faults
        #: ``(robot, cycle) -> skip | late | None``: the actuation fault on that robot's move
        #: of that cycle (a move it does not make now, it does not confirm)
        self.actuation: Callable[[int, int], str | None] | None = None
        self.partitions = Partitions(roadmap, network) if node_faults is not None else None
        #: node -> the nodes it took as dead last cycle
        self.views: dict[int, frozenset[int]] = {}
        self.live = network
        self.nodes = [
            NodePlanner(n, roadmap, network, params, failsafe=failsafe, flapsafe=flapsafe)
            for n in range(network.m)
        ]
        self.running = list(range(network.m))
        self._cycle = 0
        self._seq = 0

    def assume(self, frame: Mapping[int, int]) -> None:
        """Tell every node where the robots stand before the first cycle."""
        for node in self.nodes:
            node.assume(frame)

    def lose(self, robot: int) -> None:
        """Robot ``robot`` is dead: every node hears of it (``run``: its liveliness token goes)."""
        for node in self.nodes:
            node.lose(robot)

    def _arrives(self, src: str, dst: str, phase: str, *, last: bool = True) -> bool:
        """Whether one message arrives on time (always, without faults): any of the copies
        its sender sends (navigate.md "Repeated messages"), copy ``k`` drawn with ``seq``
        ``k`` (the phases repeated are not max-plus rounds)."""
        f = self.faults
        if f is None:
            return True
        n = copies(phase)
        seqs = range(n) if n > 1 else (self._seq,)
        arrived = [
            f.copies(src, dst, cycle=self._cycle, phase=phase, seq=k, last=last) > 0 for k in seqs
        ]
        return any(arrived)

    def _exchange(
        self,
        rec: CycleRecord,
        phase: str,
        fn: Callable[[NodePlanner, Mapping[int, Any]], Mapping[int, Any]],
        inbox: Mapping[int, Mapping[int, Any]],
        *,
        only: Sequence[int] | None = None,
    ) -> dict[int, dict[int, Any]]:
        """Run ``fn`` on every node with its inbox; return the next inboxes (dst -> src -> msg)."""
        nxt: dict[int, dict[int, Any]] = {n: {} for n in range(len(self.nodes))}
        t0 = time.perf_counter()
        for node in [self.nodes[k] for k in (self.running if only is None else only)]:
            out = fn(node, inbox.get(node.node, {}))
            sizes: dict[int, int] = {}
            dsts = sorted(out)
            for dst, msg in out.items():
                if self.faults is None or self._arrives(
                    f"node/{node.node}", f"node/{dst}", phase, last=dst == dsts[-1]
                ):
                    self._deliver(nxt, node.node, dst, msg)
                rec.messages[phase] += copies(phase)
                if self.count_bytes:
                    rec.bytes[phase] += copies(phase) * _packed_size(msg, sizes)
        rec.phase_ms[phase] += 1000.0 * (time.perf_counter() - t0)
        return nxt

    def _failover(self, cycle: int) -> None:
        """Apply the node faults of ``cycle``: who plans, on which partition."""
        nf, parts = self.node_faults, self.partitions
        if nf is None or parts is None:
            return
        restarted: list[int] = []
        for n in sorted(nf.begin(cycle)):
            if n in nf.resumed and not nf.was_adopted(n):
                continue  # a pause nobody noticed: its memory holds (nobody else moved a robot)
            node = NodePlanner(
                n,
                self.roadmap,
                self.network,
                self.params,
                failsafe=self.failsafe,
                flapsafe=self.flapsafe,
            )
            node.restarted()
            self.nodes[n] = node
            self.views.pop(n, None)  # what it took as dead is gone with its memory
            nf.watchers.pop(f"node/{n}", None)
            restarted.append(n)
        self.live = parts.of(nf.dead)
        self.running = [n for n in range(len(self.nodes)) if nf.planning(n)]
        for n in self.running:  # each on the partition of the nodes it takes as dead
            view = nf.view(f"node/{n}", cycle, self._adjacency(n))
            before = self.views.get(n, frozenset())
            self.views[n] = view
            back = exposed(parts, n, before, view) if self.flapsafe else set()
            net = parts.of(view - {n})
            self.nodes[n].repartition(net, back)
            for r in restarted:  # its token went and came back, and n never took it for dead
                if r != n and r not in before and r not in view:
                    self.nodes[n].hand_back(set(net.vertices[r]))

    def _adjacency(self, me: int) -> Callable[[int, frozenset[int]], bool]:
        """Whether a node borders node ``me`` in the partition without some others (and the
        nodes every process takes as dead)."""
        nf, parts = self.node_faults, self.partitions
        assert nf is not None and parts is not None

        def adjacent(k: int, others: frozenset[int]) -> bool:
            return parts.borders(me, k, others | nf.dead)

        return adjacent

    def _deliver(self, nxt: dict[int, dict[int, Any]], src: int, dst: int, msg: Any) -> None:
        """A message from node ``src`` reached node ``dst``: evidence that ``src`` is alive;
        handed over if ``src`` is a neighbour in ``dst``'s partition (``run``'s inbox screens
        the others out as ``non_neighbour``)."""
        if self.node_faults is not None:
            self.node_faults.hear(f"node/{dst}", src, self._cycle)
        if src in self.nodes[dst].neighbours:
            nxt[dst][src] = msg

    def _owners(self, reports: Sequence[Report], cycle: int) -> dict[int, Any]:
        """Robot -> the owner array of the partition it reports on: the nodes' live one, or,
        for a robot a flap hides a token from, the one without the nodes it takes as dead."""
        nf, parts = self.node_faults, self.partitions
        out: dict[int, Any] = {}
        if nf is None or parts is None or not nf.flaps:
            return out
        for r in reports:
            name = f"robot/{r.robot}"
            if nf.flapped(name, cycle):
                view = nf.view(name, cycle)
                if len(view) < len(self.nodes):  # every token gone: it keeps its owner (run too)
                    out[r.robot] = parts.of(view).owner
        return out

    def plan(
        self,
        cycle: int,
        reports: Sequence[Report],
        robots: Mapping[int, RobotState] | None = None,
    ) -> tuple[dict[int, Action], CycleRecord]:
        """One planning cycle: every robot's action (those that arrive). ``robots``, the
        robots' own states, model their confirmations (without them, nobody confirms)."""
        rec = CycleRecord()
        t_start = time.perf_counter()
        self._cycle, self._seq = cycle, 0
        self._failover(cycle)
        by_node: dict[int, list[Report]] = {n: [] for n in range(len(self.nodes))}
        owner = self.live.owner
        own_view = self._owners(reports, cycle)
        up = set(self.running)
        pinged = [
            n in up and self._arrives(f"node/{n}", "*", "ping") for n in range(len(self.nodes))
        ]
        if self.node_faults is not None:
            for n in range(len(self.nodes)):
                if pinged[n]:
                    self.node_faults.hear("robot", n, cycle)
        for r in reports:
            home = r.vertex if r.vertex is not None else r.start
            if r.status is Status.DONE:  # its departure, to its goal's owner
                home = r.goal
            n = int(own_view.get(r.robot, owner)[home])
            if pinged[n] and self._arrives(f"robot/{r.robot}", f"node/{n}", "report"):
                by_node[n].append(r)
            rec.messages["report"] += copies("report")
            if self.count_bytes:
                rec.bytes["report"] += copies("report") * len(msgpack.packb(to_plain(r)))
        t0 = time.perf_counter()
        inbox: dict[int, dict[int, Any]] = {n: {} for n in range(len(self.nodes))}
        for node in [self.nodes[k] for k in self.running]:
            sizes: dict[int, int] = {}
            out = node.start_cycle(cycle, by_node[node.node])
            dsts = sorted(out)
            for dst, msg in out.items():
                if self._arrives(f"node/{node.node}", f"node/{dst}", "info", last=dst == dsts[-1]):
                    self._deliver(inbox, node.node, dst, msg)
                rec.messages["info"] += 1
                if self.count_bytes:
                    rec.bytes["info"] += _packed_size(msg, sizes)
        rec.phase_ms["info"] += 1000.0 * (time.perf_counter() - t0)
        inbox = self._exchange(rec, "candidates", lambda n, m: n.on_info(m), inbox)
        inbox = self._exchange(rec, "maxplus", lambda n, m: n.on_candidates(m), inbox)
        for rnd in range(self.params.max_iterations + 2):
            active = [k for k in self.running if not self.nodes[k].maxplus_done]
            if not active:
                break
            self._seq = rnd + 1
            inbox = self._exchange(rec, "maxplus", lambda n, m: n.on_maxplus(m), inbox, only=active)
        self._seq = 0
        inbox = self._exchange(rec, "select", lambda n, m: n.select(), {})
        for _ in range(self.params.select_rounds - 1):
            inbox = self._exchange(rec, "select", lambda n, m: n.on_reselect(m), inbox)
        inbox = self._exchange(rec, "check", lambda n, m: n.on_selections(m), inbox)
        inbox = self._exchange(rec, "accel", lambda n, m: n.on_verdicts(m), inbox)
        actions, sender = self._actions(rec, inbox)
        self._follow(rec, actions, sender, robots)
        for k in self.running:
            rec.add(self.nodes[k].stats)
        if self.node_faults is not None:
            self.node_faults.end(cycle)
        rec.planning_ms = 1000.0 * (time.perf_counter() - t_start)
        return actions, rec

    def _actions(
        self, rec: CycleRecord, inbox: Mapping[int, Mapping[int, Any]]
    ) -> tuple[dict[int, Action], dict[int, int]]:
        """The action phase: the actions that arrive, and the node that sent each robot's."""
        actions: dict[int, Action] = {}
        sender: dict[int, int] = {}
        self._to_robots(
            rec, "action", lambda n: n.on_grants(inbox.get(n.node, {})), actions, sender
        )
        return actions, sender

    def _to_robots(
        self,
        rec: CycleRecord,
        phase: str,
        acts_of: Callable[[NodePlanner], Mapping[int, Action]],
        actions: dict[int, Action],
        sender: dict[int, int] | None = None,
    ) -> None:
        """One phase from the nodes to their robots: what every running node sends
        (``acts_of``); those that arrive go into ``actions`` (their node into ``sender``)."""
        t0 = time.perf_counter()
        for node in [self.nodes[k] for k in self.running]:
            acts = acts_of(node)
            for rid in sorted(acts):
                if self._arrives(f"node/{node.node}", f"robot/{rid}", phase):
                    actions[rid] = acts[rid]
                    if sender is not None:
                        sender[rid] = node.node
            rec.messages[phase] += copies(phase) * len(acts)
            if self.count_bytes:
                size = sum(len(msgpack.packb(to_plain(a))) for a in acts.values())
                rec.bytes[phase] += copies(phase) * size
        rec.phase_ms[phase] += 1000.0 * (time.perf_counter() - t0)

    def _follow(
        self,
        rec: CycleRecord,
        actions: dict[int, Action],
        sender: dict[int, int],
        robots: Mapping[int, RobotState] | None,
    ) -> None:
        """The confirm, release and follow phases (navigate.md "Confirmed acceleration"):
        the robots confirm the actions that move them, the vertex owners release vacated
        vertices, the followers' nodes send follow actions (into ``actions``)."""
        todo = sorted(actions)
        for _ in range(self.params.follow_rounds):
            todo = self._follow_round(rec, todo, actions, sender, robots)

    def _follow_round(
        self,
        rec: CycleRecord,
        todo: Sequence[int],
        actions: dict[int, Action],
        sender: dict[int, int],
        robots: Mapping[int, RobotState] | None,
    ) -> list[int]:
        """One follow round: the robots of ``todo`` confirm, the owners release, the nodes send
        this round's follow actions (into ``actions``); returns the robots they reached."""
        t0 = time.perf_counter()
        confirms: dict[int, list[Confirm]] = {n: [] for n in range(len(self.nodes))}
        succ = self.roadmap.succ
        for rid in todo:
            rb = None if robots is None else robots.get(rid)
            act = actions[rid]
            fault = None
            if self.actuation is not None and act.target is not None:
                fault = self.actuation(rid, self._cycle)
            c = None if rb is None else rb.confirmation(act, succ, fault)
            if c is None:
                continue
            n = sender[rid]
            if self._arrives(f"robot/{rid}", f"node/{n}", "confirm"):
                confirms[n].append(c)
            rec.messages["confirm"] += copies("confirm")
            if self.count_bytes:
                rec.bytes["confirm"] += copies("confirm") * len(msgpack.packb(to_plain(c)))
        rec.phase_ms["confirm"] += 1000.0 * (time.perf_counter() - t0)
        inbox = self._exchange(rec, "release", lambda n, m: n.on_confirms(confirms[n.node]), {})
        got: dict[int, Action] = {}
        self._to_robots(rec, "follow", lambda n: n.on_release(inbox.get(n.node, {})), got, sender)
        actions.update(got)
        return sorted(got)
