"""How many processes a deployment may have on this machine (docs/runtime.md, "Capacity").

Checked before anything starts: every child is a Zenoh client of the orchestrator's router,
so the router's session limit, the orchestrator's open-file limit (its sockets), the user's
and the kernel's process limits (threads count) and the memory available bound the number
of children. Each bound is derived from the machine and the runtime when the check runs; the
per-child costs are the measured ones of docs/runtime.md, "Capacity".
"""

from __future__ import annotations

import os
import resource
from dataclasses import dataclass
from pathlib import Path

from netguide.launch.errors import InputError

#: file descriptors the orchestrator holds per child (its router's socket and poll handles;
#: measured 17 -> 51 with 14 children)
CHILD_FDS = 3
#: descriptors the orchestrator needs besides its children's
RESERVE_FDS = 64
#: threads per child (the Zenoh session's runtime; measured 13)
CHILD_THREADS = 14
#: memory per child, MiB (measured PSS 14.5 MiB per child of a navigate run)
CHILD_MIB = 15.0


@dataclass(frozen=True)
class Limit:
    """At most ``processes`` children, because ``why``."""

    processes: int
    why: str


def router_sessions() -> int:
    """The number of sessions the deployment's router accepts (its config's
    ``transport/unicast/max_sessions``)."""
    from netguide.runtime.session import zenoh_config

    conf = zenoh_config("router", listen=("tcp/127.0.0.1:0",))
    return int(conf.get_json("transport/unicast/max_sessions"))


def _mem_available_mib(meminfo: Path = Path("/proc/meminfo")) -> float | None:
    try:
        for line in meminfo.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _kernel_int(path: Path) -> int | None:
    try:
        return int(path.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def limits() -> list[Limit]:
    """Every bound this machine and the runtime put on the number of children."""
    out: list[Limit] = []
    sessions = router_sessions()
    out.append(Limit(sessions, f"the Zenoh router accepts {sessions} sessions"))
    soft, _hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft != resource.RLIM_INFINITY:
        n = max(0, (soft - RESERVE_FDS) // CHILD_FDS)
        out.append(Limit(n, f"RLIMIT_NOFILE {soft} at {CHILD_FDS} descriptors per child"))
    nproc, _ = resource.getrlimit(resource.RLIMIT_NPROC)
    if nproc != resource.RLIM_INFINITY and os.geteuid() != 0:
        n = max(0, nproc // CHILD_THREADS)
        out.append(Limit(n, f"RLIMIT_NPROC {nproc} at {CHILD_THREADS} threads per child"))
    for name in ("pid_max", "threads-max"):  # every thread of every process takes a pid
        cap = _kernel_int(Path("/proc/sys/kernel") / name)
        if cap is not None:
            n = max(0, cap // CHILD_THREADS)
            out.append(Limit(n, f"kernel.{name} {cap} at {CHILD_THREADS} threads per child"))
    mib = _mem_available_mib()
    if mib is not None:
        n = int(mib // CHILD_MIB)
        out.append(Limit(n, f"{mib:.0f} MiB available at {CHILD_MIB:.0f} MiB per child"))
    return out


def process_limit() -> Limit:
    """The tightest of :func:`limits`."""
    return min(limits(), key=lambda lim: lim.processes)


def check_processes(children: int, what: str) -> None:
    """Raise :class:`InputError` (one line: the limit and why) when ``children`` processes
    are more than this machine can run; ``what`` names them (``"25 nodes, 50 robots"``)."""
    lim = process_limit()
    if children > lim.processes:
        raise InputError(
            f"{what}: {children} processes, more than this machine can run: at most "
            f"{lim.processes} ({lim.why})"
        )


def cause_in_log(path: Path, tail: int = 4096) -> str | None:
    """The last line of a child's log (the error a traceback ends with), or ``None``."""
    try:
        with path.open("rb") as f:
            f.seek(max(0, path.stat().st_size - tail))
            text = f.read().decode("utf-8", "replace")
    except OSError:
        return None
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1][:300] if lines else None
