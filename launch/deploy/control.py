"""The orchestrator's control session on the deployment's router, and the stop of every child
(docs/runtime.md "Deployment skeleton")."""

from __future__ import annotations

import contextlib
import queue
import time
from collections.abc import Iterator, Sequence
from typing import Any

from netguide.launch.deploy.supervisor import Supervisor
from netguide.runtime.access import Gate, Security
from netguide.runtime.backoff import Backoff
from netguide.runtime.faults import LINK_KINDS, FaultSpec, FaultyTransport
from netguide.runtime.keys import Keys
from netguide.runtime.session import DEFAULT_LEASE_MS, Router, RouterLinks
from netguide.runtime.wire.messages import MessageFactory, Stop
from netguide.runtime.zenoh_transport import ZenohTransport

#: wall seconds the children have, in all, to exit after ``ctl/stop``
STOP_TIMEOUT_S = 15.0


@contextlib.contextmanager
def control_session(
    run_id: str,
    keys: Keys,
    *,
    q: queue.Queue[Any],
    ready_q: queue.Queue[Any],
    verbs: Sequence[str],
    alive_role: str | None = None,
    faults: Sequence[FaultSpec] = (),
    seed: int = 0,
    gate: Gate | None = None,
    lease_ms: int = DEFAULT_LEASE_MS,
    links: RouterLinks | None = None,
) -> Iterator[tuple[dict[str, Any], Any, Router]]:
    """The deployment's router on 127.0.0.1 and the orchestrator's session on it: liveliness
    tokens (of ``alive_role``, or every role) to ``ready_q`` (with history) and ``q``, robot
    states and metrics to ``q``, a publisher for each ``ctl/<verb>``. The link faults of
    ``faults`` apply to what the orchestrator sends, as to every process. Yields the clients'
    session spec and the orchestrator's transport; both are closed on the way out. With a
    ``gate`` the router checks the run's credentials and access rules (docs/runtime.md,
    "Security"); the spec yielded is anonymous, :meth:`Gate.spec_for` gives a child its own.
    ``links`` are the router's links to other hosts (docs/runtime.md, "Across hosts"); the
    router is yielded third."""
    if gate is None:
        gate = Gate(Security(auth=False, acl=False), keys, ())
    with gate.router(lease_ms=lease_ms, links=links) as router:
        spec = router.client_spec().to_dict()
        orch: Any = ZenohTransport.on_router(router, "orchestrator/0", run_id)
        if any(f.kind in LINK_KINDS for f in faults):
            orch = FaultyTransport(orch, faults, seed)
        try:
            orch.subscribe_liveliness(keys.alive_expr(alive_role), ready_q)
            orch.subscribe_liveliness(keys.alive_expr(alive_role), q, history=False)
            orch.subscribe(keys.state_expr(), q)
            orch.subscribe(keys.metrics_expr(), q)
            for verb in verbs:
                orch.declare_publisher(keys.ctl(verb))
            yield spec, orch, router
        finally:
            orch.close()


def stop_children(
    orch: Any,
    keys: Keys,
    make: MessageFactory,
    *,
    sup: Supervisor,
    verbs: Sequence[str] = ("stop",),
) -> None:
    """Publish ``Stop`` on each ``ctl/<verb>``, again with a bounded back-off while children
    are running (a stop may be lost), for up to ``STOP_TIMEOUT_S`` in all; the supervisor's
    shutdown deals with any child left."""
    end = time.perf_counter() + STOP_TIMEOUT_S
    backoff = Backoff()
    while sup.running():
        for verb in verbs:
            orch.publish(keys.ctl(verb), make(Stop, cycle=0, phase="ctl"))
        for name in list(sup.running()):
            left = min(backoff.due(), end) - time.perf_counter()
            if left <= 0 or sup.wait_exit(name, left) is None:
                break
        if time.perf_counter() >= end:
            break
        backoff.fired()
