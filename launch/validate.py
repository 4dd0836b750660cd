"""An independent check of a multi-robot trajectory (the test oracle, and the monitor's count).

Written from the problem statement alone (navigate.md "Problem" and interfaces.md
``trace.jsonl``), sharing no code with the planners: it takes the roadmap as a plain edge list
and the positions of every robot in every frame, and reports every

* vertex conflict: two robots on one vertex in one frame;
* swap conflict: two robots traversing one edge in opposite directions between two frames;
* illegal move: a robot moving between two vertices that no edge joins (in that direction);
* illegal appearance: a robot entering somewhere other than its start, leaving the roadmap
  anywhere other than its goal, or coming back after it left.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field


@dataclass
class PlanCheck:
    vertex_conflicts: list[tuple[int, int, int, int]] = field(default_factory=list)
    swap_conflicts: list[tuple[int, int, int]] = field(default_factory=list)
    illegal_moves: list[tuple[int, int, int, int]] = field(default_factory=list)
    illegal_appearances: list[tuple[int, int, str]] = field(default_factory=list)

    @property
    def collisions(self) -> int:
        return len(self.vertex_conflicts) + len(self.swap_conflicts)

    @property
    def ok(self) -> bool:
        return not (
            self.vertex_conflicts
            or self.swap_conflicts
            or self.illegal_moves
            or self.illegal_appearances
        )

    def describe(self) -> str:
        parts = []
        for f, a, b, v in self.vertex_conflicts[:3]:
            parts.append(f"frame {f}: robots {a} and {b} both on vertex {v}")
        for f, a, b in self.swap_conflicts[:3]:
            parts.append(f"frame {f}: robots {a} and {b} swap along one edge")
        for f, r, u, v in self.illegal_moves[:3]:
            parts.append(f"frame {f}: robot {r} jumps from {u} to {v}")
        for f, r, why in self.illegal_appearances[:3]:
            parts.append(f"frame {f}: robot {r} {why}")
        return "; ".join(parts) if parts else "ok"


def validate_plan(
    edges: Iterable[tuple[int, int]],
    directed: bool,
    frames: Sequence[Mapping[int, int | None]],
    *,
    starts: Mapping[int, int] | None = None,
    goals: Mapping[int, int] | None = None,
) -> PlanCheck:
    """Check ``frames`` (``frames[t][robot]`` = vertex or ``None`` when off the roadmap)."""
    allowed: set[tuple[int, int]] = set()
    for a, b in edges:
        allowed.add((a, b))
        if not directed:
            allowed.add((b, a))
    out = PlanCheck()
    left: set[int] = set()
    for t, frame in enumerate(frames):
        seen: dict[int, int] = {}
        for r, pos in sorted(frame.items()):
            if pos is None:
                continue
            if pos in seen:
                out.vertex_conflicts.append((t, seen[pos], r, pos))
            else:
                seen[pos] = r
        if t == 0:
            for r, pos in frame.items():
                if pos is not None and starts is not None and r in starts and pos != starts[r]:
                    out.illegal_appearances.append((t, r, f"starts on {pos}, not on {starts[r]}"))
            continue
        before = frames[t - 1]
        moves: dict[tuple[int, int], int] = {}
        for r, v in frame.items():
            u = before.get(r)
            if u is None and v is not None:
                if r in left:
                    out.illegal_appearances.append((t, r, "comes back after leaving"))
                elif starts is not None and r in starts and v != starts[r]:
                    out.illegal_appearances.append((t, r, f"enters on {v}, not on {starts[r]}"))
            elif u is not None and v is None:
                left.add(r)
                if goals is not None and r in goals and u != goals[r]:
                    out.illegal_appearances.append((t, r, f"leaves from {u}, not its goal"))
            elif u is not None and v is not None and u != v:
                if (u, v) not in allowed:
                    out.illegal_moves.append((t, r, u, v))
                moves[(u, v)] = r
        for (u, v), r in moves.items():
            other = moves.get((v, u))
            if other is not None and r < other:
                out.swap_conflicts.append((t, r, other))
    return out
