"""Property: the area patrol's flood (patrol/area/flood.py) ends as without faults under any
schedule of drops, duplicates, reorderings and waits after which every link delivers."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.helpers_area import LINE, RING, STAR, TRIANGLE, Clock, Fate, Net, area, cores, outcome

TOPOLOGIES = {"line": LINE, "triangle": TRIANGLE, "ring": RING, "star": STAR}
FATES = st.lists(
    st.tuples(st.sampled_from(["ok", "drop", "dup", "wait"]), st.integers(0, 64)), max_size=120
)


def _settle(links: dict[int, list[int]], detectors: frozenset[int], fates: list[Fate]) -> object:
    clock = Clock()
    net = Net(cores(area(len(links), detectors=detectors), links, clock), clock)
    net.tick(0)
    net.run(fates)
    return outcome(net)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(sorted(TOPOLOGIES)),
    detectors=st.frozensets(st.integers(0, 2), min_size=1),
    fates=FATES,
)
def test_any_schedule_that_ends_delivering_ends_as_without_faults(
    name: str, detectors: frozenset[int], fates: list[Fate]
) -> None:
    links = TOPOLOGIES[name]
    clean = _settle(links, detectors, [])
    assert _settle(links, detectors, fates) == clean
