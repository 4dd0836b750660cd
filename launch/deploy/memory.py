"""The memory of a set of processes, from ``/proc`` (Linux): RSS and PSS in KiB.

PSS (proportional set size) splits the pages shared after a fork among the processes sharing
them, so its sum is the honest total; RSS counts every shared page once per process.
"""

from __future__ import annotations

from collections.abc import Sequence


def _kib(pid: int, field: str, path: str) -> int:
    try:
        with open(f"/proc/{pid}/{path}") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        return 0
    return 0


def memory_kib(pids: Sequence[int]) -> dict[str, int]:
    """Summed ``VmRSS`` and ``Pss`` of ``pids``, in KiB."""
    return {
        "rss_kib": sum(_kib(p, "VmRSS", "status") for p in pids),
        "pss_kib": sum(_kib(p, "Pss", "smaps_rollup") for p in pids),
    }
