"""Shared fixtures: a loopback Zenoh router on a free port, and process-listing helpers."""

from __future__ import annotations

import os
import select
import signal
from collections.abc import Iterable, Iterator

import pytest
from hypothesis import settings

# Under CI, property tests draw the same examples every run (a failure there is reproducible
# from the log); locally they explore new examples each run.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

# A shell without job control starts background commands with SIGINT ignored, and an ignored
# signal stays ignored across exec: the Ctrl-C tests' processes would never see it. A handler
# (unlike SIG_IGN) is reset to the default on exec, so every process the tests start gets
# Python's usual KeyboardInterrupt.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark each test by kind: ``processes`` (under tests/processes: real processes, a real
    Zenoh router and sessions on 127.0.0.1) and ``property`` (driven by hypothesis), so
    ``-m "not processes"`` is the quick in-process run and ``-m property`` the property tests."""
    for item in items:
        if "processes" in item.path.parts:
            item.add_marker(pytest.mark.processes)
        func = getattr(item, "function", None)
        if getattr(func, "is_hypothesis_test", False):
            item.add_marker(pytest.mark.property)


def process_state(pid: int) -> str | None:
    """The state letter of ``pid`` from ``/proc`` (``R``, ``S``, ``Z``...), ``None`` if gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            stat = f.read()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return stat.rsplit(")", 1)[1].split()[0]


def children_of(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (from ``/proc/<p>/stat``'s parent field)."""
    parent: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] not in ("Z", "X"):
            parent[int(entry)] = int(fields[1])
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        for c, pp in parent.items():
            if pp == p and c not in out:
                out.add(c)
                todo.append(c)
    return out


def running(pids: Iterable[int]) -> set[int]:
    """The pids that still run (a zombie has exited and does not count)."""
    return {p for p in pids if process_state(p) not in (None, "Z", "X")}


def wait_gone(pids: Iterable[int], timeout: float) -> set[int]:
    """Wait (on pidfds, no polling) until every pid has exited; return those still running."""
    fds = []
    for p in set(pids):
        try:
            fds.append(os.pidfd_open(p))
        except ProcessLookupError:
            continue
    try:
        pending = list(fds)
        poller = select.poll()
        for fd in pending:
            poller.register(fd, select.POLLIN)
        import time

        end = time.monotonic() + timeout
        while pending:
            left = end - time.monotonic()
            if left <= 0:
                break
            for fd, _ in poller.poll(left * 1000):
                poller.unregister(fd)
                pending.remove(fd)
    finally:
        for fd in fds:
            os.close(fd)
    return running(pids)


@pytest.fixture
def router() -> Iterator[object]:
    """A Zenoh router on ``tcp/127.0.0.1:<free port>``, scouting off."""
    from netguide.runtime.session import Router

    r = Router()
    try:
        yield r
    finally:
        r.close()
