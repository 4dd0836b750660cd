"""The benches' worker processes (docs/bench.md): each dies with the bench, so a killed bench
leaves none of its runs behind (docs/runtime.md "Supervision")."""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Iterator, Sequence
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any


def init_worker(parent: int) -> None:
    """A pool worker: it dies with the bench (a killed bench must not leave its runs behind).
    The one-thread settings reach only the libraries a worker loads itself: numpy's BLAS was
    loaded by the bench before the fork and keeps the thread count it started with."""
    from netguide.launch.deploy.forkserver import BLAS_ENV, die_with_parent

    for var, value in BLAS_ENV.items():
        os.environ.setdefault(var, value)
    if not die_with_parent(parent):
        os._exit(1)


def _child(fn: Callable[[Any], Any], item: Any, conn: Connection, parent: int) -> None:
    init_worker(parent)
    try:
        result: tuple[bool, Any] = (True, fn(item))
    except BaseException as exc:  # the parent raises it: one line naming the job's failure
        result = (False, f"{type(exc).__name__}: {exc}")
    conn.send(result)
    conn.close()


def each_fresh(fn: Callable[[Any], Any], items: Sequence[Any], workers: int) -> Iterator[Any]:
    """``fn(item)`` for every item, each in a fresh spawned process, at most ``workers`` at a
    time; the results in the order of ``items``. A child that fails or dies raises here, and
    leaving early (an error, Ctrl-C, a closed generator) kills every child still running: no
    shared task queue, so nothing a killed child held can block the bench."""
    ctx = mp.get_context("spawn")
    running: dict[int, tuple[BaseProcess, Connection]] = {}
    done: dict[int, Any] = {}
    nxt = emitted = 0
    try:
        while emitted < len(items):
            while nxt < len(items) and len(running) < max(1, workers):
                recv, send = ctx.Pipe(duplex=False)
                child: BaseProcess = ctx.Process(
                    target=_child, args=(fn, items[nxt], send, os.getpid())
                )
                child.start()
                send.close()
                running[nxt] = (child, recv)
                nxt += 1
            if emitted in done:
                yield done.pop(emitted)
                emitted += 1
                continue
            ready = wait([c for _, c in running.values()])
            for k, (p, c) in list(running.items()):
                if c not in ready:
                    continue
                try:
                    ok, value = c.recv()
                except EOFError:
                    ok, value = False, "the worker died"
                c.close()
                p.join()
                del running[k]
                if not ok:
                    raise RuntimeError(f"job {k}: {value} (exit code {p.exitcode})")
                done[k] = value
    finally:
        for p, c in running.values():
            p.kill()
            p.join()
            c.close()
