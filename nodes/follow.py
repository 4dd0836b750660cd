"""Confirmed acceleration (navigate.md "Fail-safe under loss", "Confirmed acceleration"): the
phases after the actions, in which a robot that waits behind a leaving one follows it into
the vertex it vacated, once the vacating is certain.

The action phase becomes *action → confirm → release → follow*:

* every robot that receives an action that moves it (a move, an entry, or its exit at its
  goal) confirms it to the node that sent it (:class:`~netguide.nodes.protocol.Confirm`: from,
  to) as it carries it out;
* the owner of a vertex ``w`` that holds the confirmation that ``w``'s robot leaves ``w`` on a
  granted move (or, from the second follow round on, on a confirmed acceleration of the round
  before), and not towards the follower's vertex (no swap), releases ``w`` to the follower of
  highest priority, to the follower's node (its own or a neighbour) — never when ``w`` is
  blocked;
* that node sends the follower, which was told to ``wait``, its second action of the cycle:
  ``accel`` into ``w``; in the last of the ``follow_rounds`` every robot still waiting is told
  to ``stay``. A follow of an earlier round is confirmed by its robot, so the robot behind it
  may follow in the next round: a line closes up by one robot a round.

A lost confirmation, release or follow action leaves the follower where it is: safe. A
confirmation also feeds the fail-safe memory: the confirmed robot is pinned to its target
(:meth:`~netguide.nodes.failsafe.Occupancy.settle`), a confirmed exit is gone.
:class:`Follow` is mixed into :class:`~netguide.nodes.planner.NodePlanner`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence

from netguide.nodes.arbitration import acceleration_grants
from netguide.nodes.failsafe import Occupancy
from netguide.nodes.network import SensorNetwork
from netguide.nodes.offers import CycleState
from netguide.nodes.params import PlannerParams
from netguide.nodes.protocol import Action, Confirm, Report


class Follow:
    """The confirm, release and follow phases of one node (the planner sets the fields)."""

    node: int
    s: CycleState
    mem: Occupancy
    params: PlannerParams
    network: SensorNetwork
    neighbours: tuple[int, ...]
    own_vertices: frozenset[int]
    failsafe: bool

    def _with_avoids(self, actions: dict[int, Action]) -> dict[int, Action]:
        """``actions`` with the vertex the progress rule sent each robot's way round this cycle, which
        the robot keeps until it is home and reports (navigate.md "Progress")."""
        for rid, x in self.s.avoiding.items():
            act = actions.get(rid)
            if act is not None:
                actions[rid] = dataclasses.replace(act, avoid=x)
        return actions

    def owner(self, v: int) -> int:
        return int(self.network.owner[v])

    def _own_report(self, robot: int) -> Report | None:
        k = self.s.known.get(robot)
        if k is None or k.owner != self.node:
            return None
        return k.report

    def _goal(self, robot: int) -> int | None:
        k = self.s.known.get(robot)
        return None if k is None else k.report.goal

    def _confirmed(self, c: Confirm) -> tuple[int, int] | None:
        """Take one confirmation into the fail-safe memory; ``(w, to)`` when it confirms that
        an own robot leaves ``w`` on a granted move to ``to``."""
        act = self.s.actions.get(c.robot)
        if act is None or act.kind == "wait" or (act.kind == "accel" and not act.confirm):
            return None
        if act.kind == "enter":
            if c.source is None and c.target == act.target:
                self.mem.settle(c.robot, c.target)
            return None
        r = self._own_report(c.robot)
        if r is None or r.vertex is None or c.source != r.vertex:
            return None
        if c.target is None:
            if self.params.on_arrival == "exit" and r.vertex == r.goal:
                self.mem.settle(c.robot, None)
            return None
        if c.target not in (r.vertex, act.target):
            return None
        self.mem.settle(c.robot, c.target)
        if act.kind in ("move", "accel") and c.target == act.target != r.vertex:
            return r.vertex, c.target
        return None

    def confirmers(self) -> set[int]:
        """The robots that confirm this cycle's action: those it moves (a move, an entry) and
        those that exit; in a later follow round, those the last round's follow actions move
        and that confirm them."""
        s = self.s
        if s.follow_round > 0:
            return set(s.chained)
        exits = self.params.on_arrival == "exit"
        out: set[int] = set()
        for rid, act in self.s.actions.items():
            r = self._own_report(rid)
            if act.kind == "enter" or (
                r is not None and (act.kind == "move" or (exits and r.vertex == r.goal))
            ):
                out.add(rid)
        return out

    def on_confirms(self, confirms: Sequence[Confirm]) -> dict[int, tuple[int, ...]]:
        """Take the confirmations of this node's robots; release each vertex a robot
        certainly vacates to its best follower. Returns each neighbour's followers."""
        s = self.s
        vacated: dict[int, int] = {}
        for c in sorted(confirms, key=lambda c: c.robot):
            left = self._confirmed(c)
            if left is not None:
                vacated[left[0]] = left[1]
        grants: list[tuple[int, int]] = []
        if self.params.acceleration and self.failsafe and vacated:

            def leaving_to(w: int) -> int | None:
                return None if w in s.blocked else vacated.get(w)

            grants = acceleration_grants(s.selections.values(), self.own_vertices, leaving_to)
        for rid, w in grants:
            self.mem.admit(rid, w, self._goal(rid))
            if rid in s.waiting and self._own_report(rid) is not None:
                s.released[rid] = w
                s.stats.accelerations += 1
        return {
            n: tuple(rid for rid, _w in grants if s.known[rid].owner == n)
            for n in sorted(self.follower_nodes())
        }

    def follower_nodes(self) -> set[int]:
        """The neighbours this node sends its acceleration grants and its releases to (in
        every follow round): those owning a robot whose selection (as the last selection round
        told this node) follows into one of this node's vertices. A neighbour waits only for
        the owners of the vertices its own robots follow into (``grant_senders``; for releases
        only while they wait, :meth:`release_senders`), a subset of these when both hold the
        same selections; a neighbour that waits for none is sent none."""
        s = self.s
        out: set[int] = set()
        for sel in s.selections.values():
            if sel.follow is None or sel.follow not in self.own_vertices:
                continue
            k = s.known.get(sel.robot)
            if k is not None and k.owner != self.node and k.owner in self.neighbours:
                out.add(k.owner)
        return out

    def release_senders(self) -> set[int]:
        """The neighbours whose release this node waits for in this follow round: the owners
        of the vertices its robots told to ``wait`` follow into, while not yet released. No
        other neighbour's release could move a robot of this node (:meth:`on_release`)."""
        s = self.s
        waiting = (s.selections.get(rid) for rid in s.waiting if rid not in s.released)
        return self._owning_neighbours(None if sel is None else sel.follow for sel in waiting)

    def _owning_neighbours(self, vertices: Iterable[int | None]) -> set[int]:
        """The neighbours owning one of ``vertices`` (``None`` and this node's own skipped):
        whom this node waits for in a phase (navigate.md "Who waits for whom")."""
        out: set[int] = set()
        for v in vertices:
            if v is not None:
                n = self.owner(v)
                if n != self.node and n in self.neighbours:
                    out.add(n)
        return out

    def on_release(self, releases: Mapping[int, Sequence[int]]) -> dict[int, Action]:
        """The follow actions of this round: an own robot told to ``wait`` follows into the
        vertex a neighbour (or this node) released to it; in the last round (``follow_rounds``)
        every one still waiting stays. A follow before the last round is confirmed by its robot
        (``Action.confirm``), so that the robot behind it may follow in the next round."""
        s = self.s
        s.follow_round += 1
        last = s.follow_round >= self.params.follow_rounds
        for src, lst in sorted(releases.items()):
            if src not in self.neighbours:
                continue
            for rid in lst:
                sel = s.selections.get(rid)
                if (
                    rid in s.waiting
                    and rid not in s.released
                    and sel is not None
                    and sel.follow is not None
                    and self.owner(sel.follow) == src
                ):
                    s.released[rid] = sel.follow
                    s.stats.accelerations += 1
        out: dict[int, Action] = {}
        for rid in sorted(s.waiting):
            w = s.released.get(rid)
            if w is None:
                if last:
                    out[rid] = Action(rid, None, "stay")
            elif s.actions.get(rid, Action(rid, None)).kind != "accel":
                self.mem.admit(rid, w, self._goal(rid))
                out[rid] = Action(rid, w, "accel", confirm=not last)
        out = self._with_avoids(out)
        for rid, act in out.items():
            s.actions[rid] = act
        s.chained = {rid for rid, act in out.items() if act.confirm}
        return out
