"""Pure converters between the planner's domain values (:mod:`netguide.nodes.protocol`) and
the wire models (:mod:`netguide.runtime.wire.messages`): the node's side of the wire, used by the node and robot shells.

One function pair per planner phase (navigate.md "One planning cycle")::

    phase       domain value (per destination)        wire kind
    report      protocol.Report                       messages.Report
    info        tuple[protocol.Report, ...]           messages.Info
    candidates  tuple[protocol.CandidateSet, ...]     messages.Candidates
    maxplus     protocol.MaxPlusBatch                 messages.MaxPlus
    select      tuple[protocol.Selection, ...]        messages.Selection
    check       dict[robot, bool]                     messages.Verdicts
    accel       tuple[robot, ...]                     messages.Grants
    action      protocol.Action                       messages.Action
    confirm     protocol.Confirm                      messages.Confirm
    release     tuple[robot, ...]                     messages.Grants
    follow      protocol.Action                       messages.Action

``*_wire(value, make, cycle)`` builds the message with a
:class:`~netguide.runtime.wire.messages.MessageFactory` (which fills ``run``, ``src``, ``seq``);
``*_value(msg)`` gives the domain value back. Round trips are exact: ints stay ints and
floats travel as msgpack float64, so a deployment hands every node bit for bit what
``netguide simulate`` hands it. Numpy scalars are turned into Python ones on the way out (the
wire schema is strict).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from netguide.nodes import protocol as p
from netguide.runtime.wire import messages as m

#: the wire kind of each planner phase
PHASE_KINDS: dict[str, type[m.Envelope]] = {
    "report": m.Report,
    "info": m.Info,
    "candidates": m.Candidates,
    "maxplus": m.MaxPlus,
    "select": m.Selection,
    "check": m.Verdicts,
    "accel": m.Grants,
    "action": m.Action,
    "confirm": m.Confirm,
    "release": m.Grants,
    "follow": m.Action,
}


def _opt(v: int | None) -> int | None:
    return None if v is None else int(v)


# -- report / info ---------------------------------------------------------------------------


def report_fields(r: p.Report) -> dict[str, Any]:
    """A report's fields in ``model_dump()`` form (a robot's report message)."""
    return {
        "robot": int(r.robot),
        "vertex": _opt(r.vertex),
        "prev": _opt(r.prev),
        "goal": int(r.goal),
        "status": r.status.value,
        "start": int(r.start),
        "queued_since": int(r.queued_since),
        "waited": int(r.waited),
        "pending": _opt(r.pending),
        "away": int(r.away),
        "origin": _opt(r.origin),
        "avoid": _opt(r.avoid),
    }


def report_from_entry(e: m.RobotReport | m.Report) -> p.Report:
    if e.start is None:
        raise ValueError(f"report of robot {e.robot} has no start vertex")
    return p.Report(
        robot=e.robot,
        vertex=e.vertex,
        prev=e.prev,
        goal=e.goal,
        start=e.start,
        status=p.Status(e.status),
        queued_since=e.queued_since,
        waited=e.waited,
        pending=e.pending,
        away=e.away,
        origin=e.origin,
        avoid=e.avoid,
    )


def report_wire(r: p.Report, make: m.MessageFactory, cycle: int) -> m.Report:
    return make(m.Report, cycle=cycle, phase="report", **report_fields(r))


def report_value(msg: m.Report) -> p.Report:
    return report_from_entry(msg)


#: a packed report's status code (``messages.STATUSES``) -> the status
_STATUS_OF = tuple(p.Status(v) for v in m.STATUSES)
#: a packed row -> the report it holds: relayed sightings come in the same from several
#: neighbours and for several cycles (navigate.md "Node failover"); reports are frozen, so
#: one serves them all. Cleared when it reaches :data:`_ROWS_KEPT` rows.
_REPORT_OF_ROW: dict[tuple[int, ...], p.Report] = {}
_ROWS_KEPT = 16384

#: report (by identity, held) -> its packed row's bytes: a node's info carries the same
#: report objects to each neighbour, and passes a sighting on for cycles (navigate.md
#: "Node failover"); the entry holds the report, so its id is not reused while it is kept
_PACKED_REPORT: dict[int, tuple[p.Report, bytes]] = {}


def packed_report(r: p.Report) -> bytes:
    """A report's packed row (``messages.report_row``), packed once per report object."""
    hit = _PACKED_REPORT.get(id(r))
    if hit is not None:
        return hit[1]
    row = m.pack_row(m.report_row(r))
    if len(_PACKED_REPORT) >= _ROWS_KEPT:
        _PACKED_REPORT.clear()
    _PACKED_REPORT[id(r)] = (r, row)
    return row


def _unpacked(v: int) -> int | None:
    return None if v < 0 else v


def _report_of_row(row: tuple[int, ...]) -> p.Report:
    (
        robot,
        vertex,
        prev,
        goal,
        start,
        status,
        queued_since,
        waited,
        pending,
        away,
        origin,
        avoid,
    ) = row
    if start < 0:
        raise ValueError(f"report of robot {robot} has no start vertex")
    return p.Report(
        robot=robot,
        vertex=_unpacked(vertex),
        prev=_unpacked(prev),
        goal=goal,
        start=start,
        status=_STATUS_OF[status],
        queued_since=queued_since,
        waited=waited,
        pending=_unpacked(pending),
        away=away,
        origin=_unpacked(origin),
        avoid=_unpacked(avoid),
    )


def info_wire(reports: Sequence[p.Report], make: m.MessageFactory, cycle: int) -> m.Prepared:
    packed = b"".join([packed_report(r) for r in reports])
    return make.prepared(m.Info, cycle=cycle, phase="info", reports=packed)


def info_value(msg: m.Info) -> tuple[p.Report, ...]:
    known = _REPORT_OF_ROW
    out = []
    for row in map(tuple, msg.rows().tolist()):
        r = known.get(row)
        if r is None:
            r = _report_of_row(row)
            if len(known) >= _ROWS_KEPT:
                known.clear()
            known[row] = r
        out.append(r)
    return tuple(out)


# -- candidates ------------------------------------------------------------------------------


def candidates_wire(
    sets: Sequence[p.CandidateSet], make: m.MessageFactory, cycle: int
) -> m.Prepared:
    return make.prepared(
        m.Candidates,
        cycle=cycle,
        phase="candidates",
        sets=[
            {
                "robot": int(cs.robot),
                "paths": [[int(v) for v in c.prefix] for c in cs.candidates],
                "payoffs": [float(c.payoff) for c in cs.candidates],
                "lengths": [int(c.length) for c in cs.candidates],
            }
            for cs in sets
        ],
    )


def candidates_value(msg: m.Candidates) -> tuple[p.CandidateSet, ...]:
    out = []
    for cs in msg.sets:
        if cs.lengths is None:
            raise ValueError(f"candidates of robot {cs.robot} carry no path lengths")
        out.append(
            p.CandidateSet(
                robot=cs.robot,
                candidates=tuple(
                    p.Candidate(prefix=tuple(path), length=n, payoff=f)
                    for path, n, f in zip(cs.paths, cs.lengths, cs.payoffs, strict=True)
                ),
            )
        )
    return tuple(out)


# -- max-plus --------------------------------------------------------------------------------


def maxplus_wire(b: p.MaxPlusBatch, make: m.MessageFactory, cycle: int, round_: int) -> m.Prepared:
    """Encoded at once, without a model (the hottest message; its packed fields go out as
    they are): the receiver's decode validates it as a :class:`messages.MaxPlus`."""
    return make.prepared(
        m.MaxPlus,
        cycle=cycle,
        phase="maxplus",
        iteration=int(b.iteration),
        round=int(round_),
        pairs=bytes(b.pairs),
        values=bytes(b.values),
        delta=float(b.delta),
        done=bool(b.done),
        settled=bool(b.settled),
    )


def maxplus_value(msg: m.MaxPlus) -> p.MaxPlusBatch:
    return p.MaxPlusBatch(
        iteration=msg.iteration,
        pairs=msg.pairs,
        values=msg.values,
        delta=msg.delta,
        done=msg.done,
        settled=msg.settled,
    )


# -- selection, check, accel ------------------------------------------------------------------


def selection_wire(
    sels: Sequence[p.Selection], make: m.MessageFactory, cycle: int, round_: int = 0
) -> m.Prepared:
    return make.prepared(
        m.Selection,
        cycle=cycle,
        phase="select",
        round=int(round_),
        choices={},
        moves=[
            {
                "robot": int(s.robot),
                "vertex": int(s.vertex),
                "target": _opt(s.target),
                "follow": _opt(s.follow),
                "priority": [int(s.priority[0]), int(s.priority[1])],
            }
            for s in sels
        ],
    )


def selection_value(msg: m.Selection) -> tuple[p.Selection, ...]:
    return tuple(
        p.Selection(
            robot=s.robot,
            vertex=s.vertex,
            target=s.target,
            follow=s.follow,
            priority=(s.priority[0], s.priority[1]),
        )
        for s in msg.moves
    )


def verdicts_wire(v: Mapping[int, bool], make: m.MessageFactory, cycle: int) -> m.Prepared:
    return make.prepared(
        m.Verdicts,
        cycle=cycle,
        phase="check",
        verdicts={int(r): bool(ok) for r, ok in v.items()},
    )


def verdicts_value(msg: m.Verdicts) -> dict[int, bool]:
    return dict(msg.verdicts)


def grants_wire(
    robots: Sequence[int],
    make: m.MessageFactory,
    cycle: int,
    phase: str = "accel",
    round_: int = 0,
) -> m.Prepared:
    return make.prepared(
        m.Grants, cycle=cycle, phase=phase, robots=[int(r) for r in robots], round=int(round_)
    )


def grants_value(msg: m.Grants) -> tuple[int, ...]:
    return tuple(msg.robots)


# -- action ----------------------------------------------------------------------------------


def action_wire(a: p.Action, make: m.MessageFactory, cycle: int, phase: str = "action") -> m.Action:
    """The action (phase ``action``) or follow action (phase ``follow``) of one robot."""
    mode = a.kind if a.kind in ("move", "stay", "enter", "accel", "wait") else "move"
    return make(
        m.Action,
        cycle=cycle,
        phase=phase,
        robot=int(a.robot),
        next=_opt(a.target),
        mode=mode,
        confirm=bool(a.confirm and mode == "accel"),
        avoid=_opt(a.avoid),
    )


def action_value(msg: m.Action) -> p.Action:
    return p.Action(
        robot=msg.robot,
        target=msg.next,
        kind=msg.mode,
        confirm=msg.confirm and msg.mode == "accel",
        avoid=msg.avoid,
    )


def confirm_wire(c: p.Confirm, make: m.MessageFactory, cycle: int) -> m.Confirm:
    return make(
        m.Confirm,
        cycle=cycle,
        phase="confirm",
        robot=int(c.robot),
        source=_opt(c.source),
        target=_opt(c.target),
    )


def confirm_value(msg: m.Confirm) -> p.Confirm:
    return p.Confirm(robot=msg.robot, source=msg.source, target=msg.target)


# -- by phase ---------------------------------------------------------------------------------


def phase_wire(
    phase: str, value: object, make: m.MessageFactory, cycle: int, round_: int = 0
) -> m.Prepared:
    """The wire message of a node-to-node phase value (``info`` .. ``accel``, ``release``; not
    maxplus); ``round_``: the selection or follow round (``select``, ``release``)."""
    if phase == "info":
        return info_wire(value, make, cycle)  # type: ignore[arg-type]
    if phase == "candidates":
        return candidates_wire(value, make, cycle)  # type: ignore[arg-type]
    if phase == "select":
        return selection_wire(value, make, cycle, round_)  # type: ignore[arg-type]
    if phase == "check":
        return verdicts_wire(value, make, cycle)  # type: ignore[arg-type]
    if phase in ("accel", "release"):
        return grants_wire(value, make, cycle, phase, round_)  # type: ignore[arg-type]
    raise ValueError(f"phase {phase!r} has no node-to-node converter")


def phase_value(phase: str, msg: m.Envelope) -> object:
    """The domain value of a node-to-node message; ``ValueError`` if the kind does not match
    the phase."""
    want = PHASE_KINDS.get(phase)
    if want is None or not isinstance(msg, want):
        raise ValueError(f"a {msg.kind} message in phase {phase!r}")
    if isinstance(msg, m.Info):
        return info_value(msg)
    if isinstance(msg, m.Candidates):
        return candidates_value(msg)
    if isinstance(msg, m.MaxPlus):
        return maxplus_value(msg)
    if isinstance(msg, m.Selection):
        return selection_value(msg)
    if isinstance(msg, m.Verdicts):
        return verdicts_value(msg)
    if isinstance(msg, m.Grants):
        return grants_value(msg)
    raise ValueError(f"phase {phase!r} has no node-to-node converter")
