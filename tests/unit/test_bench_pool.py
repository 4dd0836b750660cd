"""The benches' fresh-process runner (launch/bench/pool.py ``each_fresh``)."""

from __future__ import annotations

import os

import pytest

from netguide.launch.bench.pool import each_fresh


def _square_pid(x: int) -> tuple[int, int]:
    if x < 0:
        raise ValueError(f"negative {x}")
    return x * x, os.getpid()


def test_each_item_runs_in_its_own_process_and_comes_back_in_order() -> None:
    out = list(each_fresh(_square_pid, [3, 1, 2, 0], 2))
    assert [sq for sq, _ in out] == [9, 1, 4, 0]
    pids = {pid for _, pid in out}
    assert len(pids) == 4 and os.getpid() not in pids


def test_a_failing_item_raises_one_line_naming_it() -> None:
    with pytest.raises(RuntimeError, match=r"job 1: ValueError: negative -5"):
        list(each_fresh(_square_pid, [1, -5, 2], 1))
