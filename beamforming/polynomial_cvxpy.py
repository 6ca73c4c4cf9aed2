"""The reference solver of the polynomial RLSFI (RLSFIP) problem: cvxpy with Clarabel.

The problem per frequency is in :mod:`beamforming.polynomial_solver` (its entry point
:func:`~beamforming.polynomial_solver.solve_rlsfip`).

One Clarabel problem per frequency on real-stacked variables (as in
:mod:`beamforming.rlsfi_cvxpy`); the residual ``G w_i - b_i`` is replaced by the
equivalent N-row ``Lam^{1/2} Q^H w_i - Lam^{-1/2} Q^H c_i`` (same value up to a
constant, which is added back), so the problem has I N residual rows instead of I M.
"""

from __future__ import annotations

import warnings

import numpy as np

__all__ = ["solve_cvxpy"]

_EPS = np.finfo(float).eps


def _one_frequency(A, C, D, V, gamma, bb, tol):
    """One frequency with Clarabel; returns (X (K, N), status, objective)."""
    import cvxpy as cp

    I, N = C.shape
    K = V.shape[1]
    lam, Q = np.linalg.eigh(A)
    lam = np.maximum(lam, 0.0)
    pos = lam > N * _EPS * max(lam[-1], np.finfo(float).tiny)
    # ||G w - b||^2 = ||R w - t||^2 + ||b||^2 - ||t||^2 with R = Lam^1/2 Q^H,
    # t = Lam^-1/2 Q^H c (c = G^H b lies in the range of A)
    R = np.sqrt(lam)[:, None] * np.conj(Q.T)
    Tm = np.where(pos[None, :], (C @ np.conj(Q)) / np.where(pos, np.sqrt(lam), 1.0)[None], 0.0)
    const = bb - float(np.sum(np.abs(Tm) ** 2))
    Xr, Xi = cp.Variable((K, N)), cp.Variable((K, N))
    Wr, Wi = V @ Xr, V @ Xi
    Rr, Ri = R.real, R.imag
    res_r = Wr @ Rr.T - Wi @ Ri.T - Tm.real
    res_i = Wr @ Ri.T + Wi @ Rr.T - Tm.imag
    Dr, Di = D.real, D.imag
    cons = [cp.sum(cp.multiply(Dr, Wr) - cp.multiply(Di, Wi), axis=1) == 1.0,
            cp.sum(cp.multiply(Dr, Wi) + cp.multiply(Di, Wr), axis=1) == 0.0,
            cp.sum(cp.square(Wr) + cp.square(Wi), axis=1) <= 1.0 / gamma]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(res_r) + cp.sum_squares(res_i)), cons)
    t = tol
    for _ in range(3):
        try:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                prob.solve(solver=cp.CLARABEL, tol_gap_abs=t, tol_gap_rel=t, tol_feas=t,
                           max_iter=200)
        except cp.error.SolverError:
            t *= 100
            continue
        if prob.status in ("optimal", "optimal_inaccurate") and Xr.value is not None:
            return Xr.value + 1j * Xi.value, prob.status, float(prob.value) + const
        t *= 100
    raise RuntimeError(f"cvxpy/Clarabel failed: {prob.status}")


def solve_cvxpy(A, C, D, V, gamma, bb, tol):
    """Every frequency with cvxpy/Clarabel (:func:`_one_frequency`); returns
    ``X`` (F, K, N), ``W`` (F, I, N), the objective (F,) and the solver statuses."""
    F, N = C.shape[0], C.shape[2]
    K = V.shape[1]
    X = np.empty((F, K, N), complex)
    obj = np.empty(F)
    status = []
    for f in range(F):
        X[f], st, obj[f] = _one_frequency(A[f], C[f], D[f], V, gamma, bb, tol)
        status.append(st)
    W = np.einsum("ik,fkn->fin", V, X)
    return X, W, obj, status
