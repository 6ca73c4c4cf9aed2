"""Direct solver of the polynomial RLSFI (RLSFIP) problem through its Kronecker structure.

The problem per frequency (:mod:`beamforming.polynomial_solver`): minimise
``sum_i ||G w_i - b_i||^2`` over the coefficients ``X`` (K, N), ``w_i = X^T v_i``,
subject to ``d_i^T w_i = 1`` and ``||w_i||^2 <= 1 / gamma`` at every prototype i.

Where no WNG bound is active, the optimum is the equality-constrained least-squares
solution, and its Hessian ``S kron A^T`` (``S = V^T V``, ``A = G^H G``) is a Kronecker
product, so everything has a closed form (Lagrange multipliers ``nu``)::

    X = S^{-1} (V^T C + V^T diag(nu) conj(D)) A^{-T},      Z nu = 1 - (v_i^T X_0 d_i)_i,
    Z = (V S^{-1} V^T) o (D A^{-1} D^H)                     (o: elementwise product)

(``C`` rows ``c_i = G^H b_i``, ``X_0`` the first term alone). ``Z`` is the I x I Gram
matrix of the constraints in the inverse-Hessian metric: the elementwise product of a
K-term and an N-term Gram matrix (Schur: positive semidefinite), formed in
``O(I^2 (K + N))`` and factored once, instead of an interior point's
``O(K N I^2)`` per iteration. With ``A = Q Lam Q^H`` (so ``A^T = conj(Q) Lam Q^T``)
and ``beta = D Q``: ``D A^{-1} D^H = beta Lam^{-1} beta^H``.

Where the solution breaks a WNG bound (the superdirective low frequencies), the
bound is restored by *uniform* diagonal loading ``A + mu I`` (the same closed form with
``Lam + mu``): the smallest ``mu`` (regula falsi in ``log mu``) with every prototype's
``||w_i||^2 <= 1 / gamma``. That is one multiplier for all prototypes instead of one
each: a feasible point of the RLSFIP problem whose objective bounds the optimum from
above (the exact solver, ``solver="fast"``, gives the optimum with a multiplier per
prototype). It is exact wherever the bounds are inactive.

Numerically dependent constraints (at low frequencies all prototypes' transfer vectors
are nearly parallel) make ``Z`` singular: it is factored by Cholesky with complete
pivoting (LAPACK ``zpstrf``), stopping at pivots below ``rtol`` times the largest
diagonal entry; the dropped combinations carry no information at the accuracy of the
transfer functions and are met to the same accuracy by the kept ones.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack, solve_triangular

__all__ = ["solve_direct"]

#: Relative pivot threshold of the pivoted Cholesky factorisation of Z. Measured on the
#: default head's rlsfip_1d (513 frequencies; its transfer functions as computed under
#: OpenBLAS's Haswell and SandyBridge kernels, 1e-14 apart): at 1e-14 the prototype
#: weights moved by up to 26 % (median 6e-5) between the two, the pivots kept down at
#: the rounding level deciding them; at 1e-11 by at most 2.4e-6 (median 7e-8), the
#: prototypes' distortion at most 7.5e-7 and between them at most 0.005 dB
#: (tests/test_polynomial.py); at 1e-10 the distortion between prototypes reached
#: 0.028 dB.
PIVOT_RTOL = 1e-11
#: Loading search: log10(mu / mean eigenvalue of A) bracket and step limit.
_LOADING_DECADES = (-12.0, 6.0)
_MAX_STEPS = 80
#: The loading search stops where the largest norm is within this (relative, in log) below
#: its limit, or the bracket is this narrow (decades): at the root itself, so that where
#: it stops does not depend on the path (a stop anywhere within 0.1 % moved the WNG of
#: rlsfip_1d by up to 0.006 dB between OpenBLAS kernels).
_ROOT_RTOL, _ROOT_DECADES = 1e-9, 1e-9


def _psd_solve(Z, r, rtol):
    """Basic solution of ``Z nu = r`` for Hermitian PSD Z (I, I) by pivoted Cholesky."""
    scale = float(np.max(Z.diagonal().real))
    if not scale > 0:
        return np.zeros_like(r)
    L, piv, rank, info = lapack.zpstrf(Z, lower=1, tol=rtol * scale)
    if info < 0:
        raise RuntimeError(f"zpstrf failed (info {info})")
    p = piv[:rank] - 1
    L = np.tril(L[:rank, :rank])
    y = solve_triangular(L, r[p], lower=True)
    nu = np.zeros_like(r)
    nu[p] = solve_triangular(L, y, lower=True, trans="C")
    return nu


class _Kron:
    """The frequency-independent pieces and per-frequency eigenbases of a problem."""

    def __init__(self, A, C, D, V):
        self.V = V
        S = V.T @ V
        self.Sinv = np.linalg.inv(S)
        self.P = V @ self.Sinv @ V.T                                 # (I, I), projector
        lam, Q = np.linalg.eigh(A)
        self.lam = np.maximum(lam, 0.0)
        self.Qt = np.swapaxes(Q, 1, 2)
        self.gq = (V.T @ C) @ np.conj(Q)                             # V^T C conj(Q)
        self.beta = D @ Q                                            # (F, I, N)
        self.h = (V @ self.Sinv) @ self.gq                           # V S^-1 gq

    def solve(self, mu, idx=None, rtol=PIVOT_RTOL):
        """Coefficients X (F, K, N) and prototype weights W (F, I, N) at loading mu (F,)."""
        idx = np.arange(self.lam.shape[0]) if idx is None else idx
        lam = self.lam[idx]
        floor = np.finfo(float).eps * lam[:, -1:]
        lm = np.maximum(lam + mu[:, None], np.maximum(floor, np.finfo(float).tiny))
        beta, gq, h = self.beta[idx], self.gq[idx], self.h[idx]
        E = (beta / lm[:, None, :]) @ np.conj(np.swapaxes(beta, 1, 2))
        Z = self.P[None] * E
        r = 1.0 - np.sum(h * beta / lm[:, None, :], axis=2)
        nu = np.stack([_psd_solve(Z[j], r[j], rtol) for j in range(idx.size)])
        rhs = gq + self.V.T @ (nu[:, :, None] * np.conj(beta))
        X = ((self.Sinv @ rhs) / lm[:, None, :]) @ self.Qt[idx]
        return X, self.V @ X


def _loading(kr, idx, limit, rtol):
    """The smallest uniform loading with every ``||w_i||^2 <= limit`` at frequencies idx.

    Regula falsi (Illinois) on ``phi(t) = log(max_i ||w_i||^2 / limit)`` in
    ``t = log10(mu / mean(lam))``, bracketed by the decades of ``_LOADING_DECADES``;
    stops when the largest norm is within :data:`_ROOT_RTOL` below the limit or the
    bracket is :data:`_ROOT_DECADES` wide (the root itself, wherever the path went).
    """
    ref = np.maximum(np.mean(kr.lam[idx], axis=1), np.finfo(float).tiny)

    def phi(t, k):
        X, W = kr.solve(ref[k] * 10 ** t, idx[k], rtol)
        return X, W, np.log(np.max(np.sum(np.abs(W) ** 2, axis=2), axis=1) / limit)

    all_ = np.arange(idx.size)
    lo = np.full(idx.size, _LOADING_DECADES[0])
    hi = np.full(idx.size, _LOADING_DECADES[1])
    _, _, f_lo = phi(lo, all_)
    X, W, f_hi = phi(hi, all_)
    feasible = f_hi <= 0
    f_lo = np.maximum(f_lo, 1e-12)                       # the bound breaks at mu -> 0
    side = np.zeros(idx.size, int)
    for _ in range(_MAX_STEPS):
        act = np.flatnonzero(feasible & (f_hi < -_ROOT_RTOL) & (hi - lo > _ROOT_DECADES))
        if act.size == 0:
            break
        t = hi[act] - f_hi[act] * (hi[act] - lo[act]) / (f_hi[act] - f_lo[act])
        t = np.clip(t, lo[act] + 1e-4 * (hi[act] - lo[act]), hi[act])
        Xt, Wt, ft = phi(t, act)
        ok = ft <= 0
        a, b = act[ok], act[~ok]
        hi[a], f_hi[a], X[a], W[a] = t[ok], ft[ok], Xt[ok], Wt[ok]
        lo[b], f_lo[b] = t[~ok], ft[~ok]
        # Illinois: halve the function value of the end point kept twice in a row
        f_lo[a[side[a] == 1]] *= 0.5
        f_hi[b[side[b] == -1]] *= 0.5
        side[a], side[b] = 1, -1
    return X, W, np.where(feasible, ref * 10 ** hi, np.inf), feasible


def solve_direct(A, C, D, V, gamma, rtol=PIVOT_RTOL, block=32):
    """RLSFIP coefficients by the closed form, uniform loading where a bound is active.

    Parameters
    ----------
    A : ndarray, complex, shape (F, N, N)
        ``G^H G``.
    C : ndarray, complex, shape (F, I, N)
        ``G^H b_i``.
    D : ndarray, complex, shape (F, I, N)
        Prototype transfer vectors.
    V : ndarray, float, shape (I, K)
        Basis at the prototypes.
    gamma : float
        Linear WNG bound.
    rtol : float
        Pivot threshold of Z (see the module notes).
    block : int
        Frequencies processed together (memory: ``16 block I^2`` bytes for Z).

    Returns
    -------
    X : ndarray, complex, shape (F, K, N)
    W : ndarray, complex, shape (F, I, N)
    mu : ndarray, shape (F,)
        The uniform loading (0 where no bound is active, inf where even the largest
        loading broke a bound).
    feasible : ndarray of bool, shape (F,)
    """
    F, I, N = D.shape
    K = V.shape[1]
    X = np.empty((F, K, N), complex)
    W = np.empty((F, I, N), complex)
    mu = np.zeros(F)
    feasible = np.ones(F, bool)
    limit = (1.0 + 1e-9) / gamma
    for s0 in range(0, F, block):
        sl = slice(s0, s0 + block)
        kr = _Kron(A[sl], C[sl], D[sl], V)
        n = kr.lam.shape[0]
        Xb, Wb = kr.solve(np.zeros(n), rtol=rtol)
        bad = np.flatnonzero(np.max(np.sum(np.abs(Wb) ** 2, axis=2), axis=1) > limit)
        if bad.size:
            # the search meets the bound itself (the slack only spares the rounding)
            Xb[bad], Wb[bad], mu[s0 + bad], feasible[s0 + bad] = _loading(kr, bad,
                                                                           1.0 / gamma, rtol)
        X[sl], W[sl] = Xb, Wb
    return X, W, mu, feasible
