"""The cvxpy reference RLSFI solver, ``solver="cvxpy"`` of
:func:`beamforming.rlsfi.solve_rlsfi` (the study's method, kept as the reference).

One second-order-cone problem per frequency, solved by Clarabel with tight
tolerances. Complex quantities are stacked into real ones (``x = [Re w; Im w]``,
``Gs = [[Re G, -Im G], [Im G, Re G]]``) because a complex ``cp.sum_squares``
compiles element by element (see :func:`solve_rlsfi_cvxpy` on why the problem
is rebuilt per frequency instead of re-solved with cvxpy ``Parameter`` objects).
"""

from __future__ import annotations

import warnings

import numpy as np

__all__ = ["solve_rlsfi_cvxpy"]


def _cvxpy_one(G, b, d, gamma, opts, verbose=False):
    """Solve one frequency with cvxpy + Clarabel; returns (w (N,), status)."""
    import cvxpy as cp

    M, N = G.shape
    Gr, Gi = G.real, G.imag
    Gs = np.block([[Gr, -Gi], [Gi, Gr]])                         # (2M, 2N)
    bs = np.concatenate([b, np.zeros(M)])
    dr, di = d.real, d.imag
    Ds = np.array([np.concatenate([dr, -di]), np.concatenate([di, dr])])   # d^T w
    x = cp.Variable(2 * N)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(Gs @ x - bs)),
                      [Ds @ x == np.array([1.0, 0.0]), cp.sum_squares(x) <= 1.0 / gamma])
    tol = opts["tol_feas"]
    for attempt in range(3):
        o = dict(opts, tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol)
        try:
            with warnings.catch_warnings():
                # at tol = 1e-10 Clarabel sometimes stops at its "reduced" tolerances and
                # cvxpy warns "optimal_inaccurate"; the objective still agrees with the
                # exact solution to ~1e-10 relative. The status is returned.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                prob.solve(solver=cp.CLARABEL, verbose=verbose, **o)
        except cp.error.SolverError:
            # e.g. at 0 Hz, where G has rank 1: retry with 100x looser tolerances
            tol *= 100
            continue
        if prob.status in ("optimal", "optimal_inaccurate") and x.value is not None:
            st = prob.status if attempt == 0 else f"{prob.status} (tol {tol:g})"
            return x.value[:N] + 1j * x.value[N:], st
        tol *= 100
    return None, prob.status


def solve_rlsfi_cvxpy(G, b, d, gamma, tol=1e-10, verbose=False):
    """Reference solution: one Clarabel problem per frequency (real-stacked).

    ``x = [Re w; Im w]`` (2N,), ``Gs = [[Re G, -Im G], [Im G, Re G]]`` (2M, 2N),
    ``bs = [b; 0]``: minimise ``||Gs x - bs||^2`` s.t. the two real rows of
    ``d^T w = 1`` and ``||x||^2 <= 1/gamma``. The problem is built with constant data
    per frequency: a DPP version with ``Gs`` as a ``cp.Parameter`` must build the
    parameter-to-data tensor of a 2M x 2N parameter, whose compile costs far more than
    building the constant problem anew at each frequency (measured:
    docs/measurements.md, *Beamformer design*), so it is not used.

    Returns ``w`` (F, N) and the solver statuses (list of str).
    """
    F, M, N = G.shape
    w = np.empty((F, N), complex)
    status = []
    opts = dict(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, max_iter=200)
    for f in range(F):
        wf, st = _cvxpy_one(G[f], b, d[f], gamma, opts, verbose)
        if wf is None:
            raise RuntimeError(f"cvxpy/Clarabel failed at frequency index {f}: {st}")
        status.append(st)
        w[f] = wf
    return w, status
