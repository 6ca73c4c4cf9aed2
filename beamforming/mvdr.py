"""Minimum-variance beamformers with a white-noise-gain bound: superdirective, LCMV, oracle.

All three solve, per frequency ``f``, the convex QCQP::

    minimise    w^H R(f) w
    subject to  D(f)^T w = g                     (K linear constraints)
                ||w||^2 <= 1 / gamma             (WNG >= gamma, given d^T w = 1)

with ``R`` Hermitian positive semi-definite (N, N), ``D`` (N, K) the transfer vectors
of the constrained directions (the look direction first, ``g = (1, 0, ..., 0)``) and
``gamma = 10 ** (wng_db / 10)``:

* ``mvdr_superdirective``: ``R = Gamma``, the head's diffuse-field matrix
  (:func:`beamforming.measures.diffuse_matrix` on :func:`beamforming.beamformer.di_grid`,
  the matrix the directivity index uses) and ``K = 1``. Since the DI of a distortionless
  ``w`` is ``1 / (w^H Gamma w)``, this design has the largest DI of all designs that
  meet the same WNG bound, at every frequency. Without a bound it is
  ``Gamma^+ conj(d) / (d^T Gamma^+ conj(d))``; as ``gamma -> ||d||^2`` it tends to
  delay-and-sum.
* ``lcmv``: ``R = Gamma`` with extra constraints ``h_j^T w = 0`` (nulls towards known
  interferer directions).
* ``mvdr_oracle``: ``R`` = the scene's true interference-plus-reverberation
  cross-spectral matrix; an upper bound, not a fixed design.

Solution (exact, vectorised over frequencies, no per-frequency loop): with
``A = conj(D) = Q [R1; 0]`` (batched complete QR), every feasible ``w`` is
``w = w0 + V z`` with ``w0 = Q1 R1^{-H} g`` the minimum-norm solution of the constraints
and ``V = Q[:, K:]`` an orthonormal basis of their null space. As ``w0`` is orthogonal
to ``V z``, ``||w||^2 = ||w0||^2 + ||z||^2`` and the problem becomes the trust-region
subproblem ``min z^H (V^H R V) z + 2 Re(z^H V^H R w0)`` s.t.
``||z||^2 <= 1/gamma - ||w0||^2``, solved by the RLSFI solver's core
(:func:`beamforming.rlsfi_fast.solve_trust_region`). The largest achievable WNG of the
constraint set is ``1 / ||w0||^2`` (``||d||^2`` for ``K = 1``).
"""

from __future__ import annotations

import numpy as np

from beamforming.beamformer import di_grid
from beamforming.measures import diffuse_matrix, look_transfer
from beamforming.registry import register
from beamforming.rlsfi_fast import solve_trust_region
from sim.geometry import Directions

__all__ = ["solve_mvdr", "mvdr_weights", "wng_gamma", "null_directions"]

#: Constraint sets whose condition number exceeds this are treated as unreachable
#: (towards DC every direction has nearly the same transfer vector, so a null next to
#: the look direction would need weights of enormous norm).
MAX_CONSTRAINT_COND = 1e6


def wng_gamma(wng_db) -> float:
    """Linear WNG bound ``10 ** (wng_db / 10)``; ``None`` (no bound) gives 0."""
    if wng_db is None:
        return 0.0
    wng = float(wng_db)
    if not np.isfinite(wng) or abs(wng) > 100:
        raise ValueError(f"wng_db must be a finite bound in dB within +-100 (or None for no "
                         f"bound), got {wng_db!r}")
    return 10.0 ** (wng / 10.0)


def _hermitian(R, F, N, name):
    R = np.asarray(R)
    if R.shape != (F, N, N):
        raise ValueError(f"{name} must have shape (F, N, N) = ({F}, {N}, {N}), got {R.shape}")
    if not np.all(np.isfinite(R)):
        raise ValueError(f"{name} must be finite")
    R = R.astype(complex)
    return 0.5 * (R + np.conj(np.swapaxes(R, 1, 2)))


def solve_mvdr(R, D, gamma: float = 0.0, g=None):
    """Exact minimiser of ``w^H R w`` s.t. ``D^T w = g``, ``||w||^2 <= 1/gamma``.

    Parameters
    ----------
    R : ndarray, complex, shape (F, N, N)
        Hermitian positive semi-definite (e.g. a diffuse-field or noise matrix).
    D : ndarray, complex, shape (F, N, K)
        Transfer vectors of the constrained directions (``D[:, :, 0]`` = look).
    gamma : float
        Linear WNG bound (``>= 0``; 0 means no bound).
    g : array_like, shape (K,), optional
        Constraint values; default ``(1, 0, ..., 0)`` (distortionless, then nulls).

    Returns
    -------
    w : ndarray, complex, shape (F, N)
        The minimiser where ``feasible``; elsewhere the minimum-norm solution of the
        constraints (meaningless where they are degenerate).
    feasible : ndarray of bool, shape (F,)
        False where the bound exceeds the constraint set's largest WNG
        ``1 / ||w0||^2`` or the constraints are degenerate (condition number above
        :data:`MAX_CONSTRAINT_COND`).
    active : ndarray of bool, shape (F,)
        True where the WNG bound is active.
    """
    D = np.asarray(D, dtype=complex)
    if D.ndim != 3:
        raise ValueError(f"D must have shape (F, N, K), got {D.shape}")
    F, N, K = D.shape
    if not 1 <= K <= N:
        raise ValueError(f"need 1 to N = {N} constraints, got {K}")
    R = _hermitian(R, F, N, "R")
    g = np.eye(K, 1)[:, 0] if g is None else np.asarray(g, dtype=complex).reshape(K)
    A = np.conj(D)                                            # D^T w = A^H w
    Q, Rr = np.linalg.qr(A, mode="complete")                  # Q (F, N, N), Rr (F, N, K)
    R1 = Rr[:, :K, :]
    s = np.linalg.svd(R1, compute_uv=False)                   # singular values of A
    ok = s[:, -1] > s[:, 0] / MAX_CONSTRAINT_COND
    R1h = np.conj(np.swapaxes(R1, 1, 2))
    R1h = np.where(ok[:, None, None], R1h, np.eye(K))         # keep solve() finite
    y = np.linalg.solve(R1h, np.broadcast_to(g, (F, K))[:, :, None])[:, :, 0]
    w0 = np.matmul(Q[:, :, :K], y[:, :, None])[:, :, 0]
    n0 = np.sum(np.abs(y) ** 2, axis=1)                       # ||w0||^2
    feasible = ok & (gamma * n0 <= 1.0 + 1e-9)
    if K == N:
        return w0, feasible, np.ones(F, bool)
    V = Q[:, :, K:]
    Vh = np.conj(np.swapaxes(V, 1, 2))
    At = Vh @ R @ V
    At = 0.5 * (At + np.conj(np.swapaxes(At, 1, 2)))
    ct = -np.matmul(Vh, np.matmul(R, w0[:, :, None]))[:, :, 0]
    with np.errstate(divide="ignore"):
        delta2 = np.full(F, np.inf) if gamma == 0 else np.maximum(1.0 / gamma - n0, 0.0)
    z, _, active = solve_trust_region(At, ct, delta2)
    return w0 + np.matmul(V, z[:, :, None])[:, :, 0], feasible, active


def mvdr_weights(R, D, wng_db=None):
    """Minimum-variance weights with a WNG bound and graceful fall-backs, (F, N).

    Where the constraints of ``D`` (N, K) cannot be met with WNG >= ``wng_db`` (or are
    degenerate), the extra constraints are dropped (the distortionless ``K = 1``
    design); where even that misses the bound (``10 log10 ||d||^2 < wng_db``, e.g. a
    measured head towards DC), the maximum-WNG weights ``conj(d) / ||d||^2``
    (delay-and-sum) are used, as the RLSFI design does.

    Parameters
    ----------
    R : ndarray, complex, shape (F, N, N)
    D : ndarray, complex, shape (F, N, K)
        Look-direction transfer first, then the null directions.
    wng_db : float or None
        WNG bound in dB; None for no bound.
    """
    gamma = wng_gamma(wng_db)
    D = np.asarray(D, dtype=complex)
    d = D[:, :, 0]
    dd = np.sum(np.abs(d) ** 2, axis=1)
    if not np.all(dd > 0):
        raise ValueError("the look direction's transfer vector is zero at some frequency; "
                         "no distortionless beamformer exists there")
    w, feasible, _ = solve_mvdr(R, D, gamma)
    if D.shape[2] > 1 and not feasible.all():
        bad = ~feasible
        w[bad], feasible[bad], _ = solve_mvdr(np.asarray(R)[bad], D[bad, :, :1], gamma)
    das = np.conj(d) / dd[:, None]
    return np.where(feasible[:, None], w, das)


def null_directions(null_directions_deg, look: Directions) -> Directions:
    """Validated null directions from ``[(phi_deg, theta_deg), ...]`` (J >= 1 pairs)."""
    a = np.asarray(null_directions_deg, dtype=float)
    if a.ndim == 1 and a.size == 2:
        a = a[None]
    if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 1:
        raise ValueError("null_directions_deg must be a list of [phi_deg, theta_deg] pairs, "
                         f"got {null_directions_deg!r}")
    if not np.all(np.isfinite(a)) or np.any(np.abs(a[:, 0]) > 720) or \
            np.any((a[:, 1] < 0) | (a[:, 1] > 180)):
        raise ValueError("null_directions_deg: azimuths must lie within +-720 deg and polar "
                         f"angles within 0..180 deg, got {a.tolist()}")
    nd = Directions.from_degrees(a[:, 0], a[:, 1])
    cos = np.clip(nd.vectors @ look.vectors[0], -1, 1)
    if np.any(np.degrees(np.arccos(cos)) < 1.0):
        raise ValueError("null_directions_deg: a null lies within 1 deg of the look "
                         "direction; pass interferer directions away from the target")
    return nd


def _diffuse(head, freqs_hz, transfer, grid_step_deg):
    grid = di_grid(head, grid_step_deg)
    memo = getattr(transfer, "diffuse", None)        # a study's memo keeps the matrix
    if callable(memo):
        return memo(freqs_hz, grid)
    return diffuse_matrix(transfer(freqs_hz, grid), grid)


@register("mvdr_superdirective", description="superdirective MVDR: largest DI in the head's "
          "diffuse field under the WNG bound", label="Superdirective MVDR",
          colour="tab:purple")
def _superdirective(head, freqs_hz, look, *, transfer, wng_db: float | None = -20.0,
                    grid_step_deg: float = 5.0):
    d = look_transfer(head, freqs_hz, look)
    return mvdr_weights(_diffuse(head, freqs_hz, transfer, grid_step_deg), d[:, :, None],
                        wng_db)


@register("lcmv", description="LCMV: distortionless, nulls towards known interferer "
          "directions, least diffuse-field power under the WNG bound",
          scene_params=("null_directions_deg",), label="LCMV (nulls on interferers)",
          colour="tab:brown")
def _lcmv(head, freqs_hz, look, *, transfer, null_directions_deg=((270.0, 90.0),),
          wng_db: float | None = -20.0, grid_step_deg: float = 5.0):
    nd = null_directions(null_directions_deg, look)
    if nd.n >= head.n_mics:
        raise ValueError(f"null_directions_deg: {nd.n} nulls need more than {nd.n} "
                         f"microphones; the head has {head.n_mics}")
    d = look_transfer(head, freqs_hz, look)
    H = np.asarray(head.transfer(freqs_hz, nd))                # (F, J, N)
    D = np.concatenate([d[:, :, None], np.swapaxes(H, 1, 2)], axis=2)
    return mvdr_weights(_diffuse(head, freqs_hz, transfer, grid_step_deg), D, wng_db)


@register("mvdr_oracle", kind="oracle", description="oracle MVDR from the scene's true "
          "interference-plus-reverberation cross-spectra (an upper bound, not a fixed design)",
          scene_params=("noise_csd",), label="Oracle MVDR (upper bound)", colour="k")
def _oracle(head, freqs_hz, look, *, transfer, noise_csd=None, wng_db: float | None = None):
    # noise_csd[f] = E[x x^H] (F, N, N) of the microphone signals x that are not the
    # target; the output power of Y = x^T w is w^H conj(E[x x^H]) w, hence the conj.
    if noise_csd is None:
        raise ValueError("mvdr_oracle needs the scene's noise cross-spectra: pass noise_csd "
                         f"(F, N, N) = ({np.size(freqs_hz)}, {head.n_mics}, {head.n_mics})")
    d = look_transfer(head, freqs_hz, look)
    R = np.conj(_hermitian(noise_csd, d.shape[0], d.shape[1], "noise_csd"))
    return mvdr_weights(R, d[:, :, None], wng_db)
