"""How the start-up's bounds grow with the deployment (docs/runtime.md "Scale on one host"):
each readiness wait's bound and the Zenoh session lease, from the number of children."""

from __future__ import annotations

from netguide.runtime.session import DEFAULT_LEASE_MS

#: wall seconds every process of a stage has to show its liveliness token, at the least
READY_TIMEOUT_S = 120.0
#: and this much more for every child of the deployment: the router's work on the sessions'
#: declarations grows faster than their number (docs/runtime.md "Scale on one host")
READY_PER_CHILD_S = 0.5


#: the session lease grows by this much for every child past the first 200: a router busy
#: with a large start-up's declarations reads its sessions' keep-alives late, and a lease that
#: expires then closes sessions that are alive (docs/runtime.md "Scale on one host")
LEASE_PER_CHILD_MS = 10
LEASE_FREE_CHILDREN = 200


def lease_ms(children: int) -> int:
    """The Zenoh session lease of a deployment of ``children`` children (router and
    clients): :data:`~netguide.runtime.session.DEFAULT_LEASE_MS` up to 200 children."""
    extra = LEASE_PER_CHILD_MS * max(0, children - LEASE_FREE_CHILDREN)
    return DEFAULT_LEASE_MS + extra


def ready_timeout_s(children: int) -> float:
    """How long a deployment of ``children`` children has for each readiness wait: a
    stage's tokens, a child's own wait for its peers' subscriptions (``cfg["ready_s"]``)."""
    return READY_TIMEOUT_S + READY_PER_CHILD_S * max(0, children)
