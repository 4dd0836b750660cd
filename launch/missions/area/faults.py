"""The ``faults:`` of ``mission: area-patrol`` under ``netguide run`` and what they cost the
flood (docs/area-patrol.md, "A flood that survives loss").

:func:`patrol_faults` checks the config's faults against the deployment. Link faults (``drop``,
``delay``, ``duplicate``, ``reorder``, ``garbage``, ``partition``) apply to what the nodes
send their neighbours during the patrol (``Flood``, ``Echo``, ``FloodAck``; cycles are patrol
cycles; a partition, or a certain drop, needs a window). ``kill`` faults on robots are robot
losses at a patrol cycle; ``kill`` and ``pause`` faults on nodes put the node out of the
patrol, its cells adopted, and a ``restart`` brings it back (docs/area-patrol.md, "Node
faults"). Pauses and restarts of robots are refused with one line. :func:`flood_figures` sums what the nodes reported.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from typing import Any

from netguide.launch.errors import InputError
from netguide.nodes.area_shell import ECHO_TIMEOUT_S
from netguide.runtime.faults import (
    LINK_KINDS,
    DropFault,
    FaultSpec,
    KillFault,
    PartitionFault,
    PauseFault,
    RestartFault,
    parse_links,
)

#: the phases of the patrol's node links
LINK_PHASES = ("flood", "echo", "ack")
#: the per-node counters summed into ``runtime.flood``
FLOOD_COUNTS = (
    "retransmissions",
    "duplicates",
    "acks_stale",
    "echo_timeouts",
    "flood_before_start",
    "peers_dead",
    "unacked_to_dead",
)


@dataclass
class PatrolFaults:
    """``kills``: ``(patrol cycle, robot)``; ``links``: the link faults as config items;
    ``nodes``: the kills and pauses of nodes."""

    kills: list[tuple[int, int]] = field(default_factory=list)
    links: list[dict[str, Any]] = field(default_factory=list)
    nodes: list[FaultSpec] = field(default_factory=list)


def _where(i: int, f: FaultSpec) -> str:
    return f"field 'faults': faults[{i}] ({f.kind})"


def _check_link(i: int, f: FaultSpec, names: list[str]) -> None:
    forever = isinstance(f, PartitionFault) or (isinstance(f, DropFault) and f.probability >= 1)
    if forever and getattr(f, "cycles", None) is None:
        raise InputError(
            f"{_where(i, f)}: a link that never delivers needs a 'cycles' window (each patrol "
            f"cycle waits up to {ECHO_TIMEOUT_S:.0f} s for a flood across it)"
        )
    if isinstance(f, PartitionFault):
        for g in f.groups:
            for p in g:
                if p not in names:
                    raise InputError(
                        f"{_where(i, f)}: {p} is not a node; an area patrol partitions the "
                        f"nodes' links (node/0 .. node/{len(names) - 1})"
                    )
        return
    links = getattr(f, "links", "*")
    src, dst = parse_links(links)
    if not any(fnmatchcase(n, src) for n in names) or not any(fnmatchcase(n, dst) for n in names):
        raise InputError(
            f"{_where(i, f)}: links {links!r} names no node-to-node link; an area patrol "
            f"applies link faults to the nodes' links (e.g. 'node/*->node/*' or '*')"
        )
    phases = getattr(f, "phases", None)
    if phases is not None and not set(phases) & set(LINK_PHASES):
        raise InputError(
            f"{_where(i, f)}: phases {phases} are not on the patrol's node links "
            f"({', '.join(LINK_PHASES)})"
        )


def patrol_faults(faults: Sequence[FaultSpec], *, nodes: int, robots: int) -> PatrolFaults:
    """Split and check the faults of an area patrol of ``nodes`` nodes and ``robots`` robots;
    raise :class:`InputError` naming the first one it cannot apply."""
    names = [f"node/{n}" for n in range(nodes)]
    out = PatrolFaults()
    for i, f in enumerate(faults):
        if f.kind in LINK_KINDS:
            _check_link(i, f, names)
            out.links.append(f.model_dump(mode="json"))
            continue
        target = getattr(f, "target", "")
        if isinstance(f, KillFault | PauseFault | RestartFault) and target.startswith("node/"):
            ident = target.split("/", 1)[1]
            if not ident.isdigit() or int(ident) >= nodes:
                raise InputError(f"{_where(i, f)}: no {target} (node/0 .. node/{nodes - 1})")
            if nodes < 2:
                raise InputError(f"{_where(i, f)}: nobody adopts the cells of the only node")
            out.nodes.append(f)
            continue
        if not isinstance(f, KillFault) or not target.startswith("robot/"):
            raise InputError(
                f"{_where(i, f)}: mission area-patrol under netguide run takes link faults on "
                f"node links, kill, pause and restart faults on nodes and kill faults on robots "
                f"(a lost robot does not come back)"
            )
        ident = f.target.split("/", 1)[1]
        if not ident.isdigit():
            raise InputError(f"{_where(i, f)}: {f.target} is not a robot")
        if int(ident) >= robots:
            raise InputError(f"{_where(i, f)}: no {f.target} (k = {robots})")
        out.kills.append((f.cycle, int(ident)))
    return out


def flood_figures(
    counts: Mapping[str, int],
    learned: Sequence[tuple[str, int, int, int, int]],
    tick_times: Sequence[float],
) -> dict[str, Any]:
    """``runtime.flood`` of the summary: the nodes' counters summed (``counts`` keys are
    ``<node>:<counter>``), the link faults they applied by kind, and every flood a node learned
    after the cycle it was detected in, with its lateness in cycles and in patrol time (from
    the detection's tick to the last tick the node had seen when it learned)."""
    sums = {c: 0 for c in FLOOD_COUNTS}
    applied: dict[str, int] = {}
    for key, v in counts.items():
        _, _, what = key.partition(":")
        if what in sums:
            sums[what] += v
        elif what.startswith("fault_"):
            kind = what.removeprefix("fault_")
            applied[kind] = applied.get(kind, 0) + v

    def at(c: int) -> float:
        return tick_times[min(c, len(tick_times) - 1)] if tick_times else 0.0

    late = [
        {
            "node": node,
            "origin": origin,
            "order": order,
            "detected_cycle": found,
            "learned_cycle": when,
            "lateness_cycles": when - found,
            "lateness": at(when) - at(found),
        }
        for node, origin, order, found, when in sorted(learned)
        if when > found
    ]
    return {
        **sums,
        "faults": dict(sorted(applied.items())),
        "learned": len(learned),
        "late": late,
        "max_lateness_cycles": max((max(0, b - a) for *_, a, b in learned), default=0),
    }
