"""The ``hosts`` config section: the machines one deployment spreads over (docs/runtime.md,
"Across hosts").

The first host is the orchestrator's: its ``endpoint`` is where the orchestrator's router
listens for the other hosts' routers (``tcp/`` or ``udp/``, an address the others reach). Every
other host names the endpoint its own router listens on for the processes placed there (an
address of that host, with an explicit port). Without the section a run is on one host, as
before.
"""

from __future__ import annotations

import re

from pydantic import BaseModel, ConfigDict, Field, field_validator

#: a host name: a key chunk and a Zenoh user name part
_NAME = re.compile(r"^[a-z][a-z0-9-]{0,31}$")
#: what a router link or a host's listener may be (host and an explicit port)
_ENDPOINT = re.compile(r"^(tcp|udp)/(\[[0-9a-fA-F:]+\]|[A-Za-z0-9.-]+):([0-9]{1,5})$")


class HostConfig(BaseModel):
    """One machine of the deployment: its ``name`` and its router's ``endpoint``."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(description="lower-case letters, digits and '-', starting with a letter")
    endpoint: str = Field(description="tcp/<address>:<port> or udp/<address>:<port>")

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not _NAME.match(v):
            raise ValueError(
                f"host name {v!r}: lower-case letters, digits and '-', starting with a letter"
            )
        return v

    @field_validator("endpoint")
    @classmethod
    def _endpoint(cls, v: str) -> str:
        m = _ENDPOINT.match(v)
        if m is None:
            raise ValueError(f"endpoint {v!r} is not tcp/<address>:<port> or udp/<address>:<port>")
        if not 1 <= int(m.group(3)) <= 65535:
            raise ValueError(f"endpoint {v!r}: port {m.group(3)} is not in 1-65535")
        return v


def check_hosts(hosts: list[HostConfig]) -> list[HostConfig]:
    """Two hosts or more, names and endpoints each used once (one clear error otherwise)."""
    if not hosts:
        return hosts
    if len(hosts) < 2:
        raise ValueError("name two hosts or more (the first is the orchestrator's), or none")
    seen: set[str] = set()
    for h in hosts:
        if h.name in seen:
            raise ValueError(f"host name {h.name!r} is given twice")
        seen.add(h.name)
    ends = [h.endpoint for h in hosts]
    for e in ends:
        if ends.count(e) > 1:
            raise ValueError(f"endpoint {e!r} is given to two hosts")
    return hosts
