"""BLAS thread limits for the whole project (threadpoolctl), one home.

Why one thread: measured on the 2-core machine (quick study, evaluation only), forked
workers that keep OpenBLAS's default two threads each ran *slower* with two processes
(12.0 s) than one process (5.9 s) -- four spinning BLAS threads on two cores; with one
BLAS thread per worker two workers beat one. The polynomial beamformers' batched small
factorisations ran 20..180x slower with OpenBLAS's default threads (README, polynomial
beamformers). The design stage (thousands of small products: a 24 x 2522 Gram matrix
per frequency and grid) ran more than ten times slower beside other processes'
multi-threaded OpenBLAS: a call split over two threads waits at its barrier for a
descheduled thread while the neighbours' idle threads busy-wait on the cores
(``benchmarks/blas_neighbour.py`` reproduces it; figures in ``docs/measurements.md``). So every study worker, the single-process path,
the designs and the polynomial designs limit BLAS to :func:`stage_threads` threads
(one unless ``HEADROOM_BLAS_THREADS`` says otherwise); parallelism is by processes.

threadpoolctl finds every BLAS loaded in the process (numpy's and scipy's wheels ship
their own OpenBLAS, with prefixed symbols) and restores the previous limits on exit.
This module depends on threadpoolctl only, so ``beamforming`` can import it at module
level without depending on ``sim.study``.
"""

from __future__ import annotations

import os

from threadpoolctl import ThreadpoolController, threadpool_limits

__all__ = ["BLAS_THREADS_ENV", "blas_threads", "limit_blas_threads", "stage_threads"]

#: Environment variable overriding the BLAS threads of the project's stages.
BLAS_THREADS_ENV = "HEADROOM_BLAS_THREADS"
#: Refused above this (a typo such as 10000 would spawn that many threads).
_MAX_THREADS = 1024


def stage_threads() -> int:
    """BLAS threads the project's numerical stages run with: ``$HEADROOM_BLAS_THREADS``
    (an integer 1..1024; for a machine of one's own only) or 1.

    Raises
    ------
    ValueError
        ``HEADROOM_BLAS_THREADS`` set to anything but an integer in 1..1024.
    """
    raw = os.environ.get(BLAS_THREADS_ENV, "").strip()
    if not raw:
        return 1
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if not 1 <= n <= _MAX_THREADS:
        raise ValueError(f"{BLAS_THREADS_ENV} must be an integer from 1 to {_MAX_THREADS} "
                         f"(BLAS threads per process), got {raw!r}; unset it for 1")
    return n


def blas_threads(n: int | None = None) -> threadpool_limits:
    """Context manager: every loaded BLAS limited to ``n`` threads (default
    :func:`stage_threads`), restored after."""
    return threadpool_limits(limits=stage_threads() if n is None else int(n), user_api="blas")


def limit_blas_threads(n: int | None = None) -> int:
    """Limit every BLAS loaded in this process to ``n`` threads (default
    :func:`stage_threads`) for good (e.g. in a worker's initializer); returns how many
    libraries were limited."""
    blas = ThreadpoolController().select(user_api="blas")
    blas.limit(limits=stage_threads() if n is None else int(n))
    return len(blas.lib_controllers)
