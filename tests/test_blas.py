"""sim.blas: the BLAS thread limit of the project's stages (threadpoolctl)."""

from __future__ import annotations

import numpy  # noqa: F401  (loads its BLAS, so that threadpoolctl sees it)
import pytest
from threadpoolctl import threadpool_info

from sim.blas import BLAS_THREADS_ENV, blas_threads, stage_threads


def _blas_threads() -> set[int]:
    return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


def test_stage_threads_default_and_override(monkeypatch):
    monkeypatch.delenv(BLAS_THREADS_ENV, raising=False)
    assert stage_threads() == 1
    monkeypatch.setenv(BLAS_THREADS_ENV, " 3 ")
    assert stage_threads() == 3
    for bad in ("0", "-1", "two", "1.5", "100000"):
        monkeypatch.setenv(BLAS_THREADS_ENV, bad)
        with pytest.raises(ValueError, match=BLAS_THREADS_ENV):
            stage_threads()


def test_blas_threads_applies_the_stage_limit_and_restores(monkeypatch):
    if not _blas_threads():
        pytest.skip("no BLAS found by threadpoolctl")
    monkeypatch.delenv(BLAS_THREADS_ENV, raising=False)
    with blas_threads(2):
        # two threads where a BLAS allows it: one started with OPENBLAS_NUM_THREADS=1,
        # or a second copy loaded by another package, may stay at one
        outer = _blas_threads()
        with blas_threads():                     # the stage default: one thread
            assert _blas_threads() == {1}
        assert _blas_threads() == outer          # restored on exit
        monkeypatch.setenv(BLAS_THREADS_ENV, "2")
        with blas_threads(1), blas_threads():
            assert _blas_threads() == outer
