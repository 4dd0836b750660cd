"""The benches' worker processes (docs/bench.md): each dies with the bench, so a killed bench
leaves none of its runs behind (docs/runtime.md "Supervision")."""

from __future__ import annotations

import os


def init_worker(parent: int) -> None:
    """A pool worker: it dies with the bench (a killed bench must not leave its runs behind).
    The one-thread settings reach only the libraries a worker loads itself: numpy's BLAS was
    loaded by the bench before the fork and keeps the thread count it started with."""
    from netguide.launch.deploy.forkserver import BLAS_ENV, die_with_parent

    for var, value in BLAS_ENV.items():
        os.environ.setdefault(var, value)
    if not die_with_parent(parent):
        os._exit(1)
