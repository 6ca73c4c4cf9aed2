"""The one executor: the same outcomes in this process and in local processes, a
killed worker's items rerun on a fresh pool (each outcome once), failures handed back
after the retries."""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path

import pytest

from sim.evaluate.executor import Executor, check_scheduler


def _square(shared, k):
    return shared["scale"] * k * k


def _dies_once(marker_dir, k):
    """Item 1 kills its worker process the first time (no exception: the pool breaks)."""
    mark = Path(marker_dir) / f"item{k}"
    if k == 1 and not mark.exists():
        mark.write_text("killed")
        os._exit(1)
    return k * k


def _fails(shared, k):
    raise ValueError(f"item {k} cannot be done")


@pytest.mark.parametrize("workers", [1, 2])
def test_outcomes_are_the_items_values(workers):
    got = list(Executor(workers).map(_square, {"scale": 2}, range(7)))
    assert sorted(o.index for o in got) == list(range(7))
    assert {o.index: o.value for o in got} == {k: 2 * k * k for k in range(7)}
    assert all(o.error is None for o in got)


def test_a_killed_local_worker_loses_and_duplicates_nothing(tmp_path):
    got = list(Executor(2).map(_dies_once, str(tmp_path), range(6), retries=1))
    assert (tmp_path / "item1").read_text() == "killed"
    assert Counter(o.index for o in got) == Counter(range(6))      # each exactly once
    assert {o.index: o.value for o in got} == {k: k * k for k in range(6)}


@pytest.mark.parametrize("workers", [1, 2])
def test_failures_are_handed_back_after_the_retries(workers):
    got = list(Executor(workers).map(_fails, None, range(3), retries=2))
    assert sorted(o.index for o in got) == [0, 1, 2]
    assert all(isinstance(o.error, ValueError) and o.value is None for o in got)
    assert "item 2 cannot be done" in str(next(o for o in got if o.index == 2).error)


def test_a_scheduler_that_does_not_answer_is_one_line_in_seconds():
    with pytest.raises(ValueError, match="no Dask scheduler answers there"):
        check_scheduler("tcp://127.0.0.1:9", timeout_s=2.0)
    with pytest.raises(ValueError, match="is not a Dask scheduler address"):
        Executor(2, "nonsense:port")
