"""Node faults in ``mission: area-patrol`` under ``netguide run``: which nodes are out, when
and why, and how late each event was detected (docs/area-patrol.md, "Node faults").

The orchestrator is the patrol's failure detector, since it waits for every node's report each
cycle: a node it killed is out once its liveliness token is gone; a node that has not answered
a tick within :data:`SILENT_S` is out from that cycle on, and the cycle is ticked again with it
out. A node out stays out (its cells stay adopted) even when it answers again, until it is
restarted and has caught up. :class:`Outages`
keeps that record; :func:`event_lateness` reads the detections against the ticks.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from netguide.nodes.area_shell import ECHO_TIMEOUT_S
from netguide.runtime.wire.area import PatrolMetrics

#: wall seconds a node may take to answer a tick before it is out: longer than a report may
#: be held for its echoes (``ECHO_TIMEOUT_S``), so a node waiting on a cut link is not out
SILENT_S = ECHO_TIMEOUT_S + 5.0


@dataclass
class Outages:
    """The nodes out of the patrol and, for each, how it went out; ``paused``: node -> the
    cycle its pause began."""

    down: set[int] = field(default_factory=set)
    records: list[dict[str, Any]] = field(default_factory=list)
    paused: dict[int, int] = field(default_factory=dict)

    def killed(self, node: int, cycle: int) -> None:
        """``node``'s process was killed before ``cycle``'s tick and its token is gone."""
        self._out(node, cycle, how="kill", cycle=cycle, waited_s=0.0)

    def silent(self, node: int, cycle: int, waited_s: float) -> None:
        """``node`` did not answer ``cycle``'s tick within ``waited_s``."""
        how = "pause" if node in self.paused else "silent"
        self._out(node, self.paused.get(node, cycle), how=how, cycle=cycle, waited_s=waited_s)

    def back(self, node: int, cycle: int) -> None:
        """``node`` was restarted and caught up: it takes its region back in ``cycle``."""
        self.down.discard(node)
        self.paused.pop(node, None)
        for r in self.records:
            if r["node"] == f"node/{node}" and r.get("back_cycle") is None:
                r["back_cycle"] = cycle

    def _out(self, node: int, began: int, *, how: str, cycle: int, waited_s: float) -> None:
        if node in self.down:
            return
        self.down.add(node)
        self.records.append(
            {
                "node": f"node/{node}",
                "how": how,
                "fault_cycle": began,
                "down_cycle": cycle,
                "cycles_to_adopt": cycle - began,
                "wall_s_to_detect": round(waited_s, 3),
            }
        )


def merge_reports(old: PatrolMetrics | None, new: PatrolMetrics) -> PatrolMetrics:
    """A node's report of a cycle; a second one for the same cycle (after a re-tick) keeps the
    first one's detections and learned floods."""
    if old is None:
        return new
    orders = {d.order for d in new.detected}
    detected = [d for d in old.detected if d.order not in orders] + list(new.detected)
    return new.model_copy(update={"detected": detected, "learned": old.learned + new.learned})


def event_lateness(
    detections: Sequence[dict[str, Any]],
    tick_times: Sequence[float],
    tick_walls: Sequence[float],
    *,
    walls: Mapping[int, float],
    t0: float,
) -> list[dict[str, Any]]:
    """For every detected event: the first patrol cycle whose tick reached its time (when its
    owner would have seen it), the cycle it was detected in, the lateness in cycles and in
    patrol time, and the wall seconds from that cycle's first tick to the detection's report
    (``tick_times``: each cycle's patrol time; ``tick_walls``: the wall time of its first
    tick; ``walls``: order -> the wall time its detection's report came; ``t0``: the patrol
    start on the run's clock)."""
    out = []
    for d in detections:
        if d.get("what") != "event":
            continue
        due = next((c for c, t in enumerate(tick_times) if t >= d["time"] - 1e-9), d["cycle"])
        got = walls.get(d["order"])
        wall = got - tick_walls[due] if got is not None and due < len(tick_walls) else 0.0
        out.append(
            {
                "order": d["order"],
                "node": d["node"],
                "due_cycle": due,
                "detected_cycle": d["cycle"],
                "lateness_cycles": d["cycle"] - due,
                "lateness": d["detected_at"] - t0 - d["time"],
                "lateness_wall_s": round(wall, 3),
            }
        )
    return out
