"""A probe process: the smallest well-behaved member of a deployment.

It opens a Zenoh client session, declares its liveliness token, answers every ``ctl/tick``
with a :class:`~netguide.runtime.wire.messages.Heartbeat` on its metrics key and leaves on
``ctl/stop``. The runtime's multi-process tests and start-up benchmark deploy it; node and
robot shells follow the same skeleton.

``cfg`` is a plain dict: ``{"spec": SessionSpec.to_dict(), "run": str, "role": str,
"id": int | str}``.
"""

from __future__ import annotations

import logging
from typing import Any

from netguide.runtime.keys import Keys, proc_name
from netguide.runtime.session import SessionSpec
from netguide.runtime.wire.messages import Heartbeat, MessageFactory, Stop, Tick
from netguide.runtime.zenoh_transport import ZenohTransport

log = logging.getLogger(__name__)


def probe(cfg: dict[str, Any]) -> None:
    """Run one probe until ``ctl/stop`` (or SIGINT)."""
    spec = SessionSpec.from_dict(cfg["spec"])
    run, role, ident = str(cfg["run"]), str(cfg["role"]), cfg["id"]
    keys = Keys(run)
    name = proc_name(role, ident)
    make = MessageFactory(run, name)
    transport = ZenohTransport.open(spec, name, run)
    try:
        inbox = transport.subscribe(keys.ctl_expr())
        out = keys.metrics(name)
        transport.declare_publisher(out)
        transport.declare_token(keys.alive(role, ident))
        while True:
            msg = inbox.get().msg
            if isinstance(msg, Stop):
                return
            if isinstance(msg, Tick):
                transport.publish(out, make(Heartbeat, cycle=msg.cycle, phase="heartbeat"))
    finally:
        transport.close()
