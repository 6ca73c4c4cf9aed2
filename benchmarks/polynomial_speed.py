"""Design time of the polynomial RLSFI (RLSFIP) against the fixed design and other solvers.

Usage::

    python benchmarks/polynomial_speed.py                       # 1-D and 2-D, 513 frequencies
    python benchmarks/polynomial_speed.py --dim 2d --ref-freqs 8 --cvxpy-freqs 2

Default head, -20 dB, the registered default prototypes and orders
(:mod:`beamforming.polynomial_methods`): 1-D ring (72 directions), 2-D sphere_grid(5)
(2522 directions), at the study's 513 FIR frequencies (``--freqs`` evenly spread over
0..8 kHz instead). One process, one BLAS thread for every side (as the registered
designs run), each side given the same precomputed ``G``. Printed, wall and CPU seconds:

* the transfer functions ``G`` of the design grid (shared by all sides);
* the polynomial design with the default (``direct``) solver, everything after ``G``
  (:func:`beamforming.polynomial.design_rlsfip` as the registered method calls it);
* the fixed RLSFI design of the same grid for one look (90, 90 deg) and for the
  study's 7 target looks (0..180 deg in 30-deg steps, theta 90 deg), and the ratios:
  the polynomial covers the whole steering range;
* with ``--previous``, the defaults before the sweep with the fast solver (the
  previous default design) on the same frequencies;
* on ``--ref-freqs`` of the frequencies (evenly picked), the direct solver against the
  exact interior point (``fast``, the previous default solver) on the same problem:
  the time ratio and the objectives ``(direct - fast) / fast`` where no WNG bound binds
  and where one does; ``--cvxpy-freqs``: the same against cvxpy/Clarabel.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from beamforming.desired import desired_response
from beamforming.fir import fir_freqs
from beamforming.polynomial import design_rlsfip
from beamforming.polynomial_methods import design_problem
from beamforming.registry import method_params
from beamforming.rlsfi import gram
from beamforming.rlsfi_fast import solve_rlsfi_fast
from sim.blas import blas_threads
from sim.geometry import Directions
from sim.head.factory import default_head

#: The defaults before the sweep of benchmarks/polynomial_sweep.py (with the fast solver).
PREVIOUS = {"1d": dict(order=6, prototype_step_deg=7.5),
            "2d": dict(order=6, order_theta=2, prototype_step_deg=7.5,
                       prototype_theta_step_deg=10.0)}


def design(dim, head, freqs, G, solver, **params):
    """The registered default design of ``dim`` (``params`` changed) on ``freqs`` from
    the given ``G``."""
    p = dict(method_params(f"rlsfip_{dim}"), **params)
    looks, order, grid, steering = design_problem(dim, head, p)
    return design_rlsfip(head, freqs, grid, looks, order, p["wng_db"], p["beamwidth_deg"],
                         solver, G=G, steering=steering, infeasible="max_wng")


def _timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w, time.process_time() - c, out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python benchmarks/polynomial_speed.py")
    ap.add_argument("--freqs", type=int, default=0,
                    help="frequencies over 0..8 kHz (default 0: the 513 FIR frequencies)")
    ap.add_argument("--ref-freqs", type=int, default=8,
                    help="frequencies for the direct-vs-fast comparison (default 8)")
    ap.add_argument("--cvxpy-freqs", type=int, default=0,
                    help="frequencies for the direct-vs-cvxpy comparison (default 0: none)")
    ap.add_argument("--previous", action="store_true",
                    help="also time the previous defaults (order 6, 7.5-deg prototypes, "
                         "2-D (6, 2) on 10-deg rings) with the fast solver")
    ap.add_argument("--dim", choices=["1d", "2d", "both"], default="both",
                    help="default: both")
    args = ap.parse_args(argv)
    if not 0 <= args.freqs <= 513 or args.ref_freqs < 0 or args.cvxpy_freqs < 0:
        ap.error("--freqs must lie in 0..513, --ref-freqs and --cvxpy-freqs >= 0")
    head = default_head()
    freqs = fir_freqs(1024, 16000.0) if args.freqs == 0 else np.linspace(0, 8000, args.freqs)
    with blas_threads(1):
        for dim in (["1d", "2d"] if args.dim == "both" else [args.dim]):
            run(dim, head, freqs, args.ref_freqs, args.cvxpy_freqs, args.previous)


def run(dim, head, freqs, n_ref, n_cvx, previous):
    p = method_params(f"rlsfip_{dim}")
    grid = design_problem(dim, head, p)[2]
    tg, cg, G = _timed(lambda: head.transfer(freqs, grid))

    tp, cp, des = _timed(lambda: design(dim, head, freqs, G, "direct"))
    gamma = 10 ** (p["wng_db"] / 10)

    def fixed(az_list):
        A = gram(G)
        for az in az_list:
            look = Directions.from_degrees(az, 90.0)
            solve_rlsfi_fast(G, desired_response(grid, look, p["beamwidth_deg"]),
                             head.transfer(freqs, look)[:, 0], gamma, A=A)

    t1, c1, _ = _timed(lambda: fixed([90.0]))
    t7, c7, _ = _timed(lambda: fixed(np.arange(0.0, 181.0, 30.0)))
    print(f"[{dim}] order {des.order}, {des.prototypes.n} prototypes, {freqs.size} frequencies, "
          f"{grid.n} design directions, one BLAS thread")
    print(f"   G of the design grid          wall {tg:7.2f} s  cpu {cg:7.2f} s")
    print(f"   polynomial (direct)           wall {tp:7.2f} s  cpu {cp:7.2f} s  "
          f"(WNG bound binding at {np.sum(des.mu[:, 0] > 0)} frequencies)")
    print(f"   fixed RLSFI, 1 look           wall {t1:7.2f} s  cpu {c1:7.2f} s  "
          f"polynomial / fixed {cp / c1:5.1f}x (cpu)")
    print(f"   fixed RLSFI, 7 study looks    wall {t7:7.2f} s  cpu {c7:7.2f} s  "
          f"polynomial / fixed {cp / c7:5.1f}x (cpu)")
    if previous:
        tq, cq, old = _timed(lambda: design(dim, head, freqs, G, "fast", **PREVIOUS[dim]))
        print(f"   previous defaults (fast)      wall {tq:7.2f} s  cpu {cq:7.2f} s  "
              f"previous / polynomial {cq / cp:5.1f}x (cpu), order {old.order}, "
              f"{old.prototypes.n} prototypes")
    for other, n in (("fast", n_ref), ("cvxpy", n_cvx)):
        if n:
            compare(dim, head, freqs, G, other, n)


def compare(dim, head, freqs, G, other, n):
    """The direct solver against ``other`` on n of the frequencies, same problem."""
    k = np.unique(np.round(np.linspace(0, freqs.size - 1, n)).astype(int))
    td, cd, d = _timed(lambda: design(dim, head, freqs[k], G[k], "direct"))
    to, co, o = _timed(lambda: design(dim, head, freqs[k], G[k], other))
    rel = (d.objective - o.objective) / o.objective
    dk = head.transfer(freqs[k], d.prototypes)
    viol = [np.abs(np.sum(dk * x.weights_at(x.prototypes), axis=2) - 1).max() for x in (d, o)]
    free = d.mu[:, 0] == 0
    print(f"   on {k.size} frequencies: {other:5s} wall {to:7.2f} s cpu {co:7.2f} s, direct "
          f"wall {td:6.2f} s cpu {cd:6.2f} s: {other} / direct {co / cd:6.1f}x (cpu); largest "
          f"|d^T w - 1| at the prototypes: direct {viol[0]:.1e}, {other} {viol[1]:.1e}")
    for name, m in (("no bound binding", free), ("bound binding (loaded)", ~free)):
        if m.any():
            print(f"      objective (direct - {other}) / {other}, {name} ({m.sum()} f): "
                  f"{rel[m].min():+.2e} .. {rel[m].max():+.2e}")


if __name__ == "__main__":
    main()
