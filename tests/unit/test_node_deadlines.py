"""The node's phase deadlines (docs/runtime.md "Cycles and deadlines"): a phase waits
``phase_timeout`` from now, except the selections after max-plus, which are waited for a phase
deadline past the max-plus cut-off (a neighbour may iterate until then), both capped by the
realtime cycle's end."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from netguide.nodes.shell import NodeShell, Timing
from netguide.runtime.deadlines import ManualClock

pytestmark = pytest.mark.timeout(30)


def _node(at: float) -> SimpleNamespace:
    return SimpleNamespace(clock=ManualClock(at), timing=Timing(phase_timeout=0.3, budget=1.5))


def test_a_phase_waits_a_phase_deadline_from_now() -> None:
    node = _node(10.0)
    assert NodeShell._deadline(node, None).at == pytest.approx(10.3)  # type: ignore[arg-type]


def test_selections_are_waited_for_past_the_max_plus_cut_off() -> None:
    node = _node(10.05)  # max-plus done at once here; the neighbours' budgets end at 11.5
    d = NodeShell._deadline(node, None, after=11.5)  # type: ignore[arg-type]
    assert d.at == pytest.approx(11.8)
    late = NodeShell._deadline(node, None, after=9.0)  # type: ignore[arg-type]
    assert late.at == pytest.approx(10.35), "a cut-off already past: from now"


def test_the_cycle_end_caps_every_phase_deadline() -> None:
    node = _node(10.05)
    d = NodeShell._deadline(node, 11.0, after=11.5)  # type: ignore[arg-type]
    assert d.at == pytest.approx(11.0)
