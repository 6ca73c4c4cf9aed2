"""Solvers of the polynomial RLSFI (RLSFIP) design problem, one per frequency.

Per frequency, with prototype look directions ``i = 1..I``, a polynomial basis
``v(D) = (v_1(D), ..., v_K(D))`` evaluated at the prototypes (``V[i, k] = v_k(D_i)``)
and the coefficient matrix ``X`` (K, N) (row k: the microphone weights of basis term
k), the weights at prototype i are ``w_i = X^T v_i`` (row i of ``W = V X``) and::

    minimise    sum_i || G w_i - b_i ||^2
    subject to  d_i^T w_i = 1                (distortionless at every prototype)
                || w_i ||^2 <= 1 / gamma     (WNG >= gamma at every prototype)

(Mabande and Kellermann, IWAENC 2010; Barfuss et al., WASPAA 2017). With ``A = G^H G``,
``c_i = G^H b_i`` and ``S = V^T V`` the objective is the Kronecker-structured quadratic
``x^H (S kron A) x - 2 Re(g^H x) + sum ||b_i||^2`` in ``x = vec(X)``, ``g = vec(V^T C)``.

``solver="fast"``: interior-point methods on the dual, vectorised over frequencies
    (:mod:`beamforming.polynomial_ipm`, see there).

``solver="direct"``: the closed form where no WNG bound is active
    (:mod:`beamforming.polynomial_direct`): the equality-constrained least squares
    through the Kronecker structure of the Hessian, one I x I factorisation per
    frequency; where a bound is active, one uniform loading for all prototypes (a
    feasible point, not the optimum with a multiplier per prototype).

``solver="cvxpy"``: the reference
    (:mod:`beamforming.polynomial_cvxpy`, see there).
"""

from __future__ import annotations

import time

import numpy as np

from beamforming.polynomial_cvxpy import solve_cvxpy
from beamforming.polynomial_direct import solve_direct
from beamforming.polynomial_ipm import prototype_rhs, quad_objective, solve_fast
from beamforming.rlsfi import gram

__all__ = ["solve_rlsfip", "SOLVERS"]

SOLVERS = ("fast", "direct", "cvxpy")


def solve_rlsfip(G, B, D, V, wng_db=-20.0, solver="fast", tol=1e-11, max_iter=80,
                 block=64, A=None, rcond=1e-9):
    """Polynomial RLSFI coefficients for all frequencies.

    Parameters
    ----------
    G : ndarray, complex, shape (F, M, N)
        Transfer functions of the M design directions.
    B : ndarray, float, shape (M, I)
        Desired response of each prototype on the design directions.
    D : ndarray, complex, shape (F, I, N)
        Transfer vectors of the I prototype look directions.
    V : ndarray, float, shape (I, K)
        Basis functions evaluated at the prototypes; ``V^T V`` must be positive
        definite (at least K prototypes in general position).
    wng_db : float
        WNG lower bound in dB, imposed at every prototype.
    solver : {"fast", "direct", "cvxpy"}
    tol : float
        Fast solver: relative duality gap at which it stops (the objective is then
        within ``tol`` relative of the optimum); cvxpy: Clarabel's tolerances.
    max_iter, block : int
        Fast solver: iteration limit, and frequencies processed together.
    A : ndarray, shape (F, N, N), optional
        Precomputed ``G^H G``.
    rcond : float
        Fast solver: combinations of distortionless constraints with a singular value
        below ``rcond`` times the largest are met in the least-squares sense only
        (see :mod:`beamforming.polynomial_ipm`).

    Returns
    -------
    X : ndarray, complex, shape (F, K, N)
        Coefficients in the basis of ``V``; the weights at a point with basis values
        ``v`` are ``X^T v``.
    info : dict
        ``W`` (F, I, N) prototype weights, ``mu`` (F, I) WNG multipliers (inf where
        infeasible, NaN for cvxpy; for ``direct`` the uniform loading, equal for all
        prototypes), ``objective`` (F,), ``feasible`` (F,) bool (False
        where no polynomial met every bound and the minimum-norm distortionless
        polynomial was used), ``iterations`` (F,), ``status`` (cvxpy) and ``time_s``.
    """
    G, B, D, V = _checked_inputs(G, B, D, V, wng_db, solver)
    F, I = G.shape[0], V.shape[0]
    gamma = 10.0 ** (float(wng_db) / 10.0)
    t0 = time.perf_counter()
    A = gram(G) if A is None else A
    C = prototype_rhs(G, B)
    bb = float(np.sum(B ** 2))
    status = None
    if solver == "fast":
        X, W, mu, feas, iters = solve_fast(A, C, D, V, gamma, bb, tol, max_iter, block, rcond)
        obj = quad_objective(A, C, bb, W)
    elif solver == "direct":
        X, W, mu_u, feas = solve_direct(A, C, D, V, gamma)
        mu = np.repeat(mu_u[:, None], I, axis=1)
        obj = quad_objective(A, C, bb, W)
        iters = np.zeros(F, int)
    else:
        X, W, obj, status = solve_cvxpy(A, C, D, V, gamma, bb, tol)
        mu = np.full((F, I), np.nan)
        feas = np.ones(F, bool)
        iters = np.zeros(F, int)
    return X, dict(W=W, mu=mu, objective=obj, feasible=feas, iterations=iters,
                   status=status, time_s=time.perf_counter() - t0)


def _checked_inputs(G, B, D, V, wng_db, solver):
    """Refuse an unknown solver, a non-finite bound, mismatched shapes, or prototypes
    that do not determine the polynomial; returns ``G, B, D, V`` as arrays."""
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; choose one of {SOLVERS}")
    if not np.isfinite(wng_db):
        raise ValueError(f"wng_db must be finite, got {wng_db}")
    G = np.asarray(G)
    V = np.asarray(V, float)
    B = np.asarray(B, float)
    D = np.asarray(D, complex)
    F, M, N = G.shape
    I, K = V.shape
    if B.shape != (M, I) or D.shape != (F, I, N):
        raise ValueError(f"B must have shape (M, I) = ({M}, {I}) and D (F, I, N) = "
                         f"({F}, {I}, {N}); got {B.shape} and {D.shape}")
    if np.linalg.matrix_rank(V) < K:
        raise ValueError(f"the {I} prototypes do not determine a polynomial with {K} "
                         f"terms (V^T V is singular): pass more or better spread prototypes")
    if I > K * N:
        raise ValueError(f"{I} prototypes give more distortionless constraints than the "
                         f"{K * N} unknowns of a polynomial with {K} terms on {N} "
                         f"microphones: pass fewer prototypes or a higher order")
    return G, B, D, V
