"""The fast solver of the polynomial RLSFI (RLSFIP) problem: structured interior points.

The problem per frequency and the other solvers are in
:mod:`beamforming.polynomial_solver` (its entry point
:func:`~beamforming.polynomial_solver.solve_rlsfip`); this module also
holds the problem's pieces every solver shares (:func:`prototype_rhs`,
:func:`quad_objective`).

Interior-point methods on the dual, vectorised over frequencies (``solver="fast"``)
    For multipliers ``mu >= 0`` of the WNG constraints, the Lagrangian minimiser
    ``x(mu)`` under the equality constraints solves
    ``H(mu) x = g + sum_i nu_i a_i`` with ``H(mu) = S kron A + S_mu kron I``,
    ``S_mu = V^T diag(mu) V`` and ``a_i = vec(v_i conj(d_i)^T)``. ``H(mu)`` is
    factored exactly and cheaply through its structure: with ``A^T = conj(Q) Lam Q^T``
    (one ``eigh`` per frequency, before the iterations) and ``T`` the congruence with
    ``T^T S T = I``, ``T^T S_mu T = diag(sigma)`` (a K x K generalised eigenproblem),
    ``H(mu)^{-1} = F F^H`` with ``F Y = T (Y / r) Q^T``, ``r_kn = sqrt(sigma_k + lam_n)``
    -- O(K^2 N + K N^2) per vector instead of O((KN)^3). In the whitened variable
    ``u = F^{-1} x`` the equality constraints are eliminated exactly by a QR
    factorisation of ``F^H [a_1 .. a_I]`` (condition number of the constraints, not
    its square as in the Schur complement). The dual ``q(mu)`` is concave with gradient ``-s(mu)``,
    ``s_i = 1/gamma - ||w_i||^2``, and Jacobian ``ds/dmu = M``,
    ``M_ij = 2 Re <y_i, H_c^{-1} y_j>``, ``y_j = v_j w_j^T``, ``H_c^{-1}`` the inverse
    on the constraints' null space. A primal-dual Mehrotra predictor-corrector
    (:func:`_ipm_pd`) runs first; where its result is not certified, dual path
    following (:func:`_ipm`: Newton steps on ``mu_i s_i(mu) = tau`` strictly inside
    ``mu > 0, s > 0``). Both stop when the duality gap
    ``f(x(mu)) - q(mu) = sum_i mu_i s_i`` is below ``tol`` times the objective:
    ``x(mu)`` is then primal feasible and within that gap of the optimum.

Conditioning of the distortionless constraints
    The I constraints are samples of the smooth response ``d(D)^T w(D)``; with many
    prototypes per polynomial term they are numerically dependent at low
    frequencies (at 0 Hz on a sphere every prototype has the same transfer vector).
    Measured on the default head, ring, 0..180 deg: with 25 prototypes and order 6
    the constraint matrix has singular values down to 2e-15 of the largest at
    250 Hz, and Clarabel's solution, which violates the constraints by 8e-7, reaches
    an objective up to 25 % lower than any exactly distortionless polynomial (at
    1 kHz). Combinations of constraints whose singular value is below ``rcond``
    times the largest are therefore enforced in the least-squares sense only (they
    carry no information at the accuracy of the transfer functions); with well
    spread prototypes (13 for order 6, 19 for order 10, 0 dB .. -20 dB) the fast
    solver and cvxpy agree to 1e-10 relative above 250 Hz and to 3e-6 below.
"""

from __future__ import annotations

import numpy as np

__all__ = ["solve_fast", "prototype_rhs", "quad_objective"]


def prototype_rhs(G, B):
    """``C[f, i] = G[f]^H b_i``, shape (F, I, N), for real ``B`` (M, I), via G's real view."""
    Gr = np.ascontiguousarray(G, dtype=complex).view(float)          # (F, M, 2N)
    s = np.matmul(np.asarray(B, float).T[None], Gr)                  # (F, I, 2N)
    return s[..., 0::2] - 1j * s[..., 1::2]


def quad_objective(A, C, bb, W):
    """``sum_i ||G w_i - b_i||^2`` from ``A = G^H G`` (F, N, N), ``C`` (F, I, N),
    ``bb = sum_i ||b_i||^2`` and the prototype weights ``W`` (F, I, N)."""
    AW = np.matmul(W, np.swapaxes(A, 1, 2))                          # rows: (A w_i)^T
    val = np.sum(np.conj(W) * AW, axis=(1, 2)).real \
        - 2 * np.sum(np.conj(C) * W, axis=(1, 2)).real + bb
    return np.maximum(val, 0.0)


class _Chunk:
    """The fixed data of a block of frequencies and the structured solves with H(mu)."""

    def __init__(self, A, C, D, V, gamma, bb, rcond):
        self.V = V                                                   # (I, K) real
        self.gamma, self.bb = gamma, bb
        self.A, self.C, self.D = A, C, D
        lam, Q = np.linalg.eigh(A)                                   # A = Q diag(lam) Q^H
        self.lam = np.maximum(lam, 0.0)
        self.Qc, self.Qt = np.conj(Q), np.swapaxes(Q, 1, 2)          # A^T = conj(Q) L Q^T
        self.S = V.T @ V
        self.Linv = np.linalg.inv(np.linalg.cholesky(self.S))        # S = L L^T
        self.g = np.einsum("ik,fin->fkn", V, C)                      # V^T C, (F, K, N)
        # constraints conj(a_i) . x = 1 with a_i = v_i conj(d_i)^T, (F, I, K, N), replaced
        # by orthonormal combinations; combinations with a singular value below
        # rcond * the largest are numerically dependent (see the module docstring) and dropped
        F, I, N = D.shape
        K = V.shape[1]
        a = V[None, :, :, None] * np.conj(D)[:, :, None, :]
        U, sv, Vh = np.linalg.svd(np.conj(a.reshape(F, I, K * N)), full_matrices=False)
        keep = sv > rcond * sv[:, :1]
        self.keep = keep                      # a prefix: singular values are sorted
        self.rhs = np.where(keep, np.sum(np.conj(U), axis=1) / np.where(keep, sv, 1.0), 0.0)
        self.a = (np.conj(Vh) * keep[:, :, None]).reshape(F, I, K, N)

    def take(self, idx):
        new = object.__new__(_Chunk)
        for k, v in vars(self).items():
            new.__dict__[k] = v[idx] if isinstance(v, np.ndarray) and v.ndim >= 2 \
                and k not in ("V", "Linv", "S") else v
        return new

    def factor(self, mu):
        """``F`` with ``H(mu)^{-1} = F F^H``: the congruence ``T`` and the scale ``r``."""
        Smu = np.einsum("ik,fi,il->fkl", self.V, mu, self.V)
        Bm = self.Linv[None] @ Smu @ self.Linv.T[None]
        sigma, E = np.linalg.eigh(0.5 * (Bm + np.swapaxes(Bm, 1, 2)))
        T = self.Linv.T[None] @ E                                    # T^T S T = I
        r = np.sqrt(np.maximum(sigma, 0.0)[:, :, None] + self.lam[:, None, :])
        return T, r

    def fh(self, fac, R):
        """``F^H R`` for R (F, Rn, K, N): ``(T^T R conj(Q)) / r``."""
        T, r = fac
        return (np.matmul(np.swapaxes(T, 1, 2)[:, None], R) @ self.Qc[:, None]) / r[:, None]

    def f(self, fac, Y):
        """``F Y`` for Y (F, K, N): ``T (Y / r) Q^T``."""
        T, r = fac
        return np.matmul(T, Y / r) @ self.Qt

    def constraint_basis(self, fac, full=False):
        """Orthonormal basis ``Ub`` (F, KN, I) of ``Bm = F^H [a_1 .. a_I]`` (QR; the
        dropped constraints are zero columns, last) and, with ``full``, the coordinates
        ``c = R^{-H} rhs`` of the minimum-norm solution of ``Bm^H u = rhs`` in it."""
        F, I, K, N = self.a.shape
        Bc = np.swapaxes(self.fh(fac, self.a).reshape(F, I, K * N), 1, 2)
        Qb, Rb = np.linalg.qr(Bc)
        Ub = Qb * self.keep[:, None, :]
        Ubh = np.conj(np.swapaxes(Ub, 1, 2))
        if not full:
            return Ub, Ubh
        both = self.keep[:, :, None] & self.keep[:, None, :]
        Rk = np.where(both, Rb, np.eye(I)[None])
        c = np.linalg.solve(np.conj(np.swapaxes(Rk, 1, 2)), self.rhs[:, :, None])[:, :, 0]
        return Ub, Ubh, c

    def state(self, mu, derivative=False):
        """x(mu), prototype weights W, slacks s and (optionally) M = ds/dmu.

        In the whitened variable ``u = F^{-1} x`` the problem is the minimum of
        ``||u||^2 - 2 Re(gt^H u)`` on ``Bm^H u = rhs`` with ``gt = F^H g``,
        ``Bm = F^H [a_1 .. a_I] = Ub R``: ``u = (I - Pi) gt + Ub R^{-H} rhs``
        (``Pi = Ub Ub^H``).
        """
        F, I = mu.shape
        K, N = self.g.shape[1:]
        fac = self.factor(mu)
        gt = self.fh(fac, self.g[:, None])[:, 0].reshape(F, K * N)
        Ub, Ubh, c = self.constraint_basis(fac, full=True)
        u = gt - (Ub @ (Ubh @ gt[:, :, None]))[:, :, 0] + (Ub @ c[:, :, None])[:, :, 0]
        X = self.f(fac, u.reshape(F, K, N))
        W = np.einsum("ik,fkn->fin", self.V, X)
        s = 1.0 / self.gamma - np.sum(W.real ** 2 + W.imag ** 2, axis=2)
        if not derivative:
            return X, W, s, None
        Yv = self.V[None, :, :, None] * W[:, :, None, :]             # y_j = v_j w_j^T
        Yf = np.swapaxes(self.fh(fac, Yv).reshape(F, I, K * N), 1, 2)
        Yp = Yf - Ub @ (Ubh @ Yf)
        M = 2.0 * (np.conj(np.swapaxes(Yf, 1, 2)) @ Yp).real
        return X, W, s, 0.5 * (M + np.swapaxes(M, 1, 2))

    def objective(self, W):
        return quad_objective(self.A, self.C, self.bb, W)


def _ipm(ch, tol, max_iter):
    """Path following on the dual, with the Lagrangian minimiser kept exact.

    Every iterate is ``x(mu)``, the exact minimiser of the Lagrangian under the
    equality constraints (:meth:`_Chunk.state`), so it is dual feasible and, while
    ``s(mu) > 0``, primal feasible with duality gap ``sum_i mu_i s_i``. Newton steps on
    the perturbed complementarity ``mu_i s_i(mu) = tau`` (``J = diag(s) + diag(mu) M``,
    ``tau`` a twentieth of the mean of ``mu_i s_i``), kept strictly inside
    ``mu > 0``, ``s > 0`` (fraction to the boundary, then halving until every WNG bound
    holds). The method stops when the gap is below ``tol`` times the objective.
    """
    F, I = ch.C.shape[:2]
    tiny = np.finfo(float).tiny
    mu = np.repeat(np.maximum(np.mean(ch.lam, axis=1), tiny)[:, None], I, axis=1)
    # a strictly feasible start: raise mu until every prototype's WNG bound holds
    X, W, s, _ = ch.state(mu)
    for _ in range(12):
        bad = ~np.all(s > 0, axis=1)
        if not bad.any():
            break
        mu[bad] *= 100.0
        X[bad], W[bad], s[bad], _ = ch.take(bad).state(mu[bad])
    feasible = np.all(s > 0, axis=1)
    done = ~feasible
    iters = np.zeros(F, int)
    for _ in range(max_iter):
        obj = ch.objective(W)
        gap = np.sum(mu * s, axis=1)
        done |= gap <= tol * np.maximum(obj, tiny)
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        iters[act] += 1
        sub = ch.take(act)
        _, _, s_a, Mj = sub.state(mu[act], derivative=True)
        mu_a = mu[act]
        tau = 0.05 * gap[act] / I
        J = s_a[:, :, None] * np.eye(I)[None] + mu_a[:, :, None] * Mj
        step = np.linalg.solve(J, (tau[:, None] - mu_a * s_a)[:, :, None])[:, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(step < 0, -mu_a / step, np.inf)
        alpha = np.minimum(1.0, 0.99 * ratio.min(axis=1))
        pending = np.ones(act.size, bool)
        for _ in range(40):                     # backtrack until s stays positive
            k = np.flatnonzero(pending)
            trial = mu_a[k] + alpha[k, None] * step[k]
            Xt, Wt, st, _ = sub.take(k).state(trial)
            ok = np.all(st > 0, axis=1)
            kk = act[k[ok]]
            mu[kk], X[kk], W[kk], s[kk] = trial[ok], Xt[ok], Wt[ok], st[ok]
            pending[k[ok]] = False
            alpha[k[~ok]] *= 0.5
            if not pending.any():
                break
    return X, W, mu, feasible, iters


def _ipm_pd(ch, tol, max_iter):
    """Primal-dual interior point (Mehrotra predictor-corrector) for every frequency.

    Variables: the coefficients ``x`` (kept on ``A^H x = 1``), the multipliers
    ``mu > 0`` and explicit slacks ``s > 0`` of ``||w_i||^2 + s_i = 1/gamma``.
    Eliminating ``ds`` and ``dmu`` from the Newton system leaves
    ``H(mu) dx + sum_i (2 mu_i / s_i) y_i Re<y_i, dx> = q`` on the constraints' null
    space; with ``dx = H_c^{-1} q - sum_i (2 mu_i / s_i) t_i H_c^{-1} y_i`` the real
    unknowns ``t_i = Re<y_i, dx>`` solve the I x I system
    ``(I + M diag(mu / s)) t = Re<Y, H_c^{-1} q>`` (``M`` as in :meth:`_Chunk.state`),
    so a step costs one factorisation of ``H(mu)`` and I + 2 structured solves.
    Converged: gap ``sum mu_i s_i <= tol f`` and primal residuals
    ``| ||w_i||^2 + s_i - 1/gamma | <= 1e-10 / gamma``; typically 7-18 steps. Where it
    does not converge (many nearly dependent active constraints), :func:`_ipm` runs.
    """
    F, I = ch.C.shape[:2]
    tiny = np.finfo(float).tiny
    ig = 1.0 / ch.gamma
    mu0 = np.repeat(np.maximum(np.mean(ch.lam, axis=1), tiny)[:, None], I, axis=1)
    mu = mu0.copy()
    X, W, sx, _ = ch.state(mu)
    s = np.maximum(sx, 0.1 * ig)              # the slack variables start inside
    iters = np.zeros(F, int)
    done = np.zeros(F, bool)
    failed = np.zeros(F, bool)
    for _ in range(max_iter):
        gap = np.sum(mu * s, axis=1)
        rp = ig - np.sum(W.real ** 2 + W.imag ** 2, axis=2) - s      # s(x) - s
        obj = ch.objective(W)
        done |= (gap <= tol * np.maximum(obj, tiny)) \
            & np.all(np.abs(rp) <= 1e-10 * ig, axis=1)
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        iters[act] += 1
        sub = ch.take(act)
        mu_a, s_a, X_a = mu[act], s[act], X[act]
        dX, ds2, dmu2, alpha = _pd_step(sub, mu_a, s_a, X_a, W[act], rp[act], gap[act])
        X[act] = X_a + alpha[:, None, None] * dX
        s[act] = s_a + alpha[:, None] * ds2
        mu[act] = mu_a + alpha[:, None] * dmu2
        W[act] = np.einsum("ik,fkn->fin", ch.V, X[act])
        # a breakdown (overflow in a degenerate problem) leaves it to the dual path
        bad = ~(np.all(np.isfinite(mu), axis=1) & np.all(np.isfinite(X), axis=(1, 2)))
        if bad.any():
            failed |= bad
            done |= bad
            mu[bad], X[bad], W[bad], s[bad] = mu0[bad], 0.0, 0.0, ig
    # converged: gap below tol f and every ||w_i||^2 within 1e-10 / gamma of its slack,
    # i.e. the WNG bound holds to 4e-10 dB
    return X, W, mu, done & ~failed, iters


def _pd_step(sub, mu_a, s_a, X_a, W_a, rp_a, gap_a):
    """One Mehrotra predictor-corrector step of :func:`_ipm_pd` on the active chunk
    ``sub``: multipliers ``mu_a`` and slacks ``s_a`` (fa, I), coefficients ``X_a``
    (fa, K, N), prototype weights ``W_a`` (fa, I, N), primal residuals ``rp_a`` (fa, I)
    and gaps ``gap_a`` (fa,).

    Returns the direction ``(dX, ds, dmu)`` and the step length ``alpha`` (fa,),
    0.99 of the largest that keeps ``s`` and ``mu`` positive.
    """
    I = sub.C.shape[1]
    K, N = sub.g.shape[1:]
    tiny = np.finfo(float).tiny
    fa = mu_a.shape[0]
    fac = sub.factor(mu_a)
    Ub, Ubh = sub.constraint_basis(fac)
    Smu = np.einsum("ik,fi,il->fkl", sub.V, mu_a, sub.V)
    rd = sub.S[None] @ X_a @ np.swapaxes(sub.A, 1, 2) + Smu @ X_a - sub.g   # H x - g
    Yv = sub.V[None, :, :, None] * W_a[:, :, None, :]                       # y_i
    Yf = np.swapaxes(sub.fh(fac, Yv).reshape(fa, I, K * N), 1, 2)
    Yp = Yf - Ub @ (Ubh @ Yf)                                    # (I - Pi) F^H y_i
    M = 2.0 * (np.conj(np.swapaxes(Yf, 1, 2)) @ Yp).real
    Jt = np.eye(I)[None] + M * (mu_a / s_a)[:, None, :]

    def direction(rc):
        # Newton direction for the complementarity residual rc = mu s - target
        coef = (rc + mu_a * rp_a) / s_a
        q = -rd + np.einsum("fi,fikn->fkn", coef, Yv)
        qf = sub.fh(fac, q[:, None])[:, 0].reshape(fa, K * N)
        qp = qf - (Ub @ (Ubh @ qf[:, :, None]))[:, :, 0]
        rhs = np.einsum("fmi,fm->fi", np.conj(Yf), qp).real
        t = np.linalg.solve(Jt, rhs[:, :, None])[:, :, 0]
        uw = qp - np.einsum("fmi,fi->fm", Yp, 2 * mu_a / s_a * t)
        ds = rp_a - 2 * t
        return sub.f(fac, uw.reshape(fa, K, N)), ds, (-rc - mu_a * ds) / s_a

    # predictor (affine), then Mehrotra's centring and second-order correction
    _, ds, dmu = direction(mu_a * s_a)
    a_aff = _max_step(s_a, mu_a, ds, dmu)
    g_aff = np.sum((mu_a + a_aff[:, None] * dmu) * (s_a + a_aff[:, None] * ds), axis=1)
    tau = (g_aff / np.maximum(gap_a, tiny)) ** 3 * gap_a / I
    dX, ds2, dmu2 = direction(mu_a * s_a + ds * dmu - tau[:, None])
    alpha = 0.99 * _max_step(s_a, mu_a, ds2, dmu2)
    return dX, ds2, dmu2, alpha


def _max_step(s_a, mu_a, ds, dmu):
    """The largest step <= 1 along ``(ds, dmu)`` that keeps every ``s`` and ``mu`` >= 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = np.where(ds < 0, -s_a / ds, np.inf).min(axis=1)
        r2 = np.where(dmu < 0, -mu_a / dmu, np.inf).min(axis=1)
    return np.minimum(1.0, np.minimum(r1, r2))


def _max_wng(ch):
    """The limit of the shrinking feasible set: minimise sum_i ||w_i||^2 subject to the
    distortionless constraints (the polynomial counterpart of delay-and-sum)."""
    sub = object.__new__(_Chunk)
    sub.__dict__.update(vars(ch))
    sub.lam = np.zeros_like(ch.lam)
    sub.g = np.zeros_like(ch.g)
    X, W, _, _ = sub.state(np.ones(ch.C.shape[:2]))
    return X, W


def solve_fast(A, C, D, V, gamma, bb, tol, max_iter, block, rcond):
    F, I, N = C.shape
    K = V.shape[1]
    X = np.empty((F, K, N), complex)
    W = np.empty((F, I, N), complex)
    mu = np.zeros((F, I))
    feas = np.ones(F, bool)
    iters = np.zeros(F, int)
    for s0 in range(0, F, block):
        sl = slice(s0, s0 + block)
        ch = _Chunk(A[sl], C[sl], D[sl], V, gamma, bb, rcond)
        X[sl], W[sl], mu[sl], conv, iters[sl] = _ipm_pd(ch, tol, max_iter // 2)
        if not conv.all():                      # the robust dual path where needed
            k = np.flatnonzero(~conv)
            Xk, Wk, mk, fk, ik = _ipm(ch.take(k), tol, max_iter)
            k = k + s0
            X[k], W[k], mu[k], feas[k] = Xk, Wk, mk, fk
            iters[k] += ik
        bad = ~feas[sl]
        if bad.any():
            idx = np.flatnonzero(bad) + s0
            X[idx], W[idx] = _max_wng(ch.take(bad))
            mu[idx] = np.inf
    return X, W, mu, feas, iters
