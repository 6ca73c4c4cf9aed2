"""Polynomial RLSFI beamformers (RLSFIP): one design, steered continuously.

Structure (Kajala and Hamalainen, ICASSP 2001; Mabande and Kellermann, IWAENC 2010;
Barfuss et al., HRTF-based RLSFIP and WASPAA 2017)::

    w_n(f, D) = sum_k D_az^{p_k} D_el^{q_k} w_{n,k}(f)

with the steering coordinates ``D = (D_az, D_el)`` in [-1, 1] mapped linearly from the
look azimuth and polar angle over the steering range. 1-D: ``q_k = 0``, ``p_k = 0..P``
(the look stays in the design plane). 2-D: a *tensor* degree ``(P, Q)``, every
``p <= P`` with every ``q <= Q``. Tensor rather than total degree because the two
directions need very different degrees: the weights vary with the look azimuth over a
wide range (half the ring by default) but with the polar angle only over +-20 deg, so
``P`` must be high while a low ``Q`` suffices (:mod:`beamforming.polynomial_methods`);
a total degree ``p + q <= P`` would spend ``P (P+1) / 2`` extra
terms on mixed high powers of ``D_el`` that the narrow elevation range does not
need, and the tensor grid of prototypes is exactly unisolvent for the tensor space.

The design is one convex problem per frequency over all prototype looks ``D_i``
(:func:`beamforming.polynomial_solver.solve_rlsfip`): the least-squares fit of each
prototype's beampattern to its desired response, distortionless and WNG >= gamma at
every prototype (``solver="fast"``: exact; ``"direct"``: exact where no WNG bound is
active, one uniform loading where one is, :mod:`beamforming.polynomial_direct`;
``"cvxpy"``: the Clarabel reference). Internally the polynomial is expanded in Chebyshev polynomials
``T_p(D_az) T_q(D_el)`` (well conditioned for high P); :attr:`PolynomialDesign.coefficients`
gives the same polynomial in the monomials of the structure above, which the FIR
branches (Farrow structure) use: ``y(t) = sum_k D_az(t)^{p_k} D_el(t)^{q_k} y_k(t)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev

from beamforming.desired import gaussian_lobe
from beamforming.fir import fir_filters, fir_freqs
from beamforming.polynomial_solver import SOLVERS, solve_rlsfip
from sim.checks import check_freqs
from sim.geometry import Directions, great_circle_angle

__all__ = ["PolynomialDesign", "SteeringRange", "design_rlsfip", "branch_outputs",
           "steer_output"]

_ANGLE_TOL_DEG = 1e-6


@dataclass(frozen=True)
class SteeringRange:
    """The looks a polynomial design covers, and their coordinates in [-1, 1].

    Attributes
    ----------
    azimuth_deg : (float, float)
        Lowest and highest look azimuth in degrees (``hi - lo`` in (0, 360]); looks are
        compared modulo 360 deg.
    theta_deg : (float, float)
        Lowest and highest polar angle in degrees; equal for a 1-D design (the plane).
    """

    azimuth_deg: tuple
    theta_deg: tuple

    @property
    def two_d(self) -> bool:
        return self.theta_deg[1] > self.theta_deg[0]

    def describe(self) -> str:
        a, t = self.azimuth_deg, self.theta_deg
        el = f"theta {t[0]:g}..{t[1]:g} deg" if self.two_d else f"theta = {t[0]:g} deg"
        return f"azimuth {a[0]:g}..{a[1]:g} deg, {el}"

    def coords(self, looks: Directions) -> np.ndarray:
        """Steering coordinates (n, 2) of ``looks``; ValueError for a look outside."""
        lo, hi = self.azimuth_deg
        az = lo + np.mod(np.asarray(looks.azimuth_deg) - lo, 360.0)
        # a look just below lo (rounding) is at lo, not at lo + 360
        az = np.where(az > lo + 360.0 - _ANGLE_TOL_DEG, lo, az)
        th = np.asarray(looks.theta_deg)
        t0, t1 = self.theta_deg
        out = (az > hi + _ANGLE_TOL_DEG) | (th < t0 - _ANGLE_TOL_DEG) | \
            (th > t1 + _ANGLE_TOL_DEG)
        if np.any(out):
            i = int(np.flatnonzero(out)[0])
            raise ValueError(
                f"look (azimuth {looks.azimuth_deg[i]:g} deg, theta {th[i]:g} deg) lies "
                f"outside the steering range of this polynomial design "
                f"({self.describe()}); pass a look inside it or design with a range "
                f"that covers it")
        d_az = np.clip(2.0 * (az - lo) / (hi - lo) - 1.0, -1.0, 1.0)
        d_el = (np.clip(2.0 * (th - t0) / (t1 - t0) - 1.0, -1.0, 1.0) if self.two_d
                else np.zeros_like(th))
        return np.stack([d_az, d_el], axis=1)


def _exponents(order) -> np.ndarray:
    """(K, 2) exponents (p, q) of the tensor basis of degree ``order`` = P or (P, Q)."""
    P, Q = (order, 0) if np.ndim(order) == 0 else tuple(order)
    for name, v in (("order", P), ("elevation order", Q)):
        if int(v) != v or v < 0 or v > 30:
            raise ValueError(f"{name} must be an integer in 0..30, got {v}")
    p, q = np.meshgrid(np.arange(int(P) + 1), np.arange(int(Q) + 1), indexing="ij")
    return np.stack([p.ravel(), q.ravel()], axis=1)


def _cheb_basis(coords, exponents) -> np.ndarray:
    """Chebyshev tensor basis ``T_p(D_az) T_q(D_el)`` at coords (n, 2): (n, K)."""
    P, Q = exponents.max(axis=0)
    Ta = chebyshev.chebvander(coords[:, 0], P)
    Te = chebyshev.chebvander(coords[:, 1], Q)
    return Ta[:, exponents[:, 0]] * Te[:, exponents[:, 1]]


def _cheb_to_monomial(exponents) -> np.ndarray:
    """(K, K) matrix ``Cm`` with monomial coefficients = ``Cm @`` Chebyshev coefficients."""
    P, Q = exponents.max(axis=0)

    def one(n):
        m = np.zeros((n + 1, n + 1))
        for j in range(n + 1):
            c = chebyshev.cheb2poly(np.eye(n + 1)[j])
            m[:c.size, j] = c
        return m

    ma, me = one(P), one(Q)
    return ma[np.ix_(exponents[:, 0], exponents[:, 0])] * me[np.ix_(exponents[:, 1],
                                                                       exponents[:, 1])]


@dataclass(frozen=True, eq=False)
class PolynomialDesign:
    """Result of :func:`design_rlsfip`.

    Attributes
    ----------
    coefficients : ndarray, complex, shape (F, K, N)
        Monomial coefficients ``w_{n,k}(f)``: ``w(f, D) = sum_k D_az^p_k D_el^q_k
        coefficients[f, k]``.
    exponents : ndarray, int, shape (K, 2)
        ``(p_k, q_k)`` of each term (``q_k = 0`` in 1-D).
    freqs_hz : ndarray, shape (F,)
    steering : SteeringRange
    prototypes : Directions
        The I prototype looks.
    order : int or (int, int)
    wng_bound_db : float
    prototype_wng_db : ndarray, shape (F, I)
        Achieved WNG at each prototype, dB.
    objective : ndarray, shape (F,)
        ``sum_i ||G w(D_i) - b_i||^2``.
    mu : ndarray, shape (F, I)
        WNG multipliers (fast solver; NaN for cvxpy, inf where infeasible).
    feasible : ndarray of bool, shape (F,)
        False where no polynomial met every WNG bound and the minimum-norm
        distortionless polynomial was used (``infeasible="max_wng"``).
    solver : str
    design_time_s : float
    """

    coefficients: np.ndarray
    exponents: np.ndarray
    freqs_hz: np.ndarray
    steering: SteeringRange
    prototypes: Directions
    order: object
    wng_bound_db: float
    prototype_wng_db: np.ndarray
    objective: np.ndarray
    mu: np.ndarray
    feasible: np.ndarray
    solver: str
    design_time_s: float
    cheb_coefficients: np.ndarray

    @property
    def n_terms(self) -> int:
        """Number K of polynomial terms (branches)."""
        return self.exponents.shape[0]

    def coords(self, looks: Directions) -> np.ndarray:
        """Steering coordinates (n, 2) in [-1, 1] (ValueError outside the range)."""
        return self.steering.coords(looks)

    def weights_at(self, looks: Directions) -> np.ndarray:
        """Weights for several looks, shape (F, n, N)."""
        V = _cheb_basis(self.coords(looks), self.exponents)            # (n, K)
        return np.einsum("ik,fkn->fin", V, self.cheb_coefficients)

    def weights(self, look: Directions) -> np.ndarray:
        """Weights (F, N) steered to ``look`` (length 1, inside the steering range)."""
        if not isinstance(look, Directions) or look.n != 1:
            raise ValueError("look must be a Directions of length 1")
        return self.weights_at(look)[:, 0, :]

    def fir_branches(self, fs: float, length: int, window=None) -> np.ndarray:
        """FIR filters of every branch, shape (K, N, L) (modelling delay L/2).

        Requires the design frequencies to be ``fir_freqs(length, fs)``. Branch k
        filtered and summed over microphones gives ``y_k(t)``; see
        :func:`branch_outputs` and :func:`steer_output`.
        """
        f = fir_freqs(length, fs)
        if f.shape != self.freqs_hz.shape or not np.allclose(f, self.freqs_hz):
            raise ValueError(f"the design's frequencies are not fir_freqs({length}, {fs:g}); "
                             f"design at those {f.size} frequencies to get FIR branches")
        return np.stack([fir_filters(self.coefficients[:, k], fs, length, window=window)
                         for k in range(self.n_terms)])


def branch_outputs(branches, signals) -> np.ndarray:
    """Branch signals ``y_k = sum_n h_{k,n} * x_n``, shape (K, T + L - 1).

    Parameters
    ----------
    branches : ndarray, float, shape (K, N, L)
        :meth:`PolynomialDesign.fir_branches`.
    signals : ndarray, float, shape (N, T)
        Microphone signals.
    """
    from scipy.signal import fftconvolve

    h = np.asarray(branches, float)
    x = np.asarray(signals, float)
    if h.ndim != 3 or x.ndim != 2 or x.shape[0] != h.shape[1]:
        raise ValueError(f"branches must be (K, N, L) and signals (N, T) with the same N; "
                         f"got {h.shape} and {x.shape}")
    return fftconvolve(h, x[None], axes=2).sum(axis=1)


def steer_output(branch_signals, exponents, coords_t) -> np.ndarray:
    """``y(t) = sum_k D_az(t)^p_k D_el(t)^q_k y_k(t)`` for a time-varying look.

    Parameters
    ----------
    branch_signals : ndarray, shape (K, T)
    exponents : ndarray, int, shape (K, 2)
        :attr:`PolynomialDesign.exponents`.
    coords_t : ndarray, shape (T, 2) or (2,)
        Steering coordinates per sample (:meth:`PolynomialDesign.coords` of the look
        trajectory), or one fixed look.
    """
    y = np.asarray(branch_signals)
    e = np.asarray(exponents)
    c = np.atleast_2d(np.asarray(coords_t, float))
    if c.shape[0] == 1:
        c = np.repeat(c, y.shape[1], axis=0)
    if y.shape[0] != e.shape[0] or c.shape != (y.shape[1], 2):
        raise ValueError(f"need branch signals (K, T), exponents (K, 2) and coords (T, 2); "
                         f"got {y.shape}, {e.shape}, {c.shape}")
    powers = c[:, 0][None] ** e[:, 0:1] * c[:, 1][None] ** e[:, 1:2]    # (K, T)
    return np.sum(powers * y, axis=0)


def _default_range(looks: Directions, two_d: bool) -> SteeringRange:
    az = np.asarray(looks.azimuth_deg)
    mean = np.rad2deg(np.angle(np.mean(np.exp(1j * np.deg2rad(az)))))
    un = mean + np.mod(az - mean + 180.0, 360.0) - 180.0
    th = np.asarray(looks.theta_deg)
    if not two_d and np.ptp(th) > _ANGLE_TOL_DEG:
        raise ValueError("a 1-D design (order an integer) needs every prototype in one "
                         f"plane; the prototypes span theta {th.min():g}..{th.max():g} deg "
                         "(pass order=(P, Q) for a 2-D design)")
    lo = float(np.mod(un.min(), 360.0))
    hi = lo + float(np.ptp(un))
    if hi <= lo or (two_d and np.ptp(th) <= 0):
        raise ValueError("the prototypes span no steering range: pass prototypes with "
                         "different azimuths (and polar angles in 2-D)")
    return SteeringRange((lo, hi), (float(th.min()), float(th.max())))


def design_rlsfip(head, freqs_hz, directions: Directions, looks: Directions, order,
                  wng_db: float = -20.0, beamwidth_deg: float = 20.0, solver: str = "fast",
                  *, G=None, transfer=None, steering: SteeringRange | None = None,
                  infeasible: str = "error", tol: float = 1e-11) -> PolynomialDesign:
    """Design a polynomial RLSFI beamformer over prototype look directions.

    Parameters
    ----------
    head : HeadModel
        Any object with ``transfer(freqs_hz, directions) -> (F, M, N)``.
    freqs_hz : array_like, shape (F,)
    directions : Directions
        The M design directions (``ring_grid`` in 1-D, ``sphere_grid`` in 2-D).
    looks : Directions
        The I prototype looks (at least K of them, spread over the range).
    order : int or (int, int)
        ``P`` (1-D, polynomial in azimuth) or ``(P, Q)`` (2-D, tensor degree in azimuth
        and polar angle).
    wng_db, beamwidth_deg : float
        WNG bound at every prototype (dB) and the desired response's -3 dB width (deg).
    solver : {"fast", "direct", "cvxpy"}
        See :mod:`beamforming.polynomial_solver`.
    G : ndarray, shape (F, M, N), optional
        Precomputed transfers of ``directions``.
    transfer : callable, optional
        ``(freqs_hz, directions) -> (F, M, N)`` instead of ``head.transfer``.
    steering : SteeringRange, optional
        Default: the range the prototypes span.
    infeasible : {"error", "max_wng"}
        Where no polynomial meets every prototype's WNG bound: raise, or use the
        minimum-norm distortionless polynomial there (flagged in ``feasible``).
    tol : float
        Relative duality gap of the fast solver.

    Returns
    -------
    PolynomialDesign
    """
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; choose one of {SOLVERS}")
    if infeasible not in ("error", "max_wng"):
        raise ValueError(f"infeasible must be 'error' or 'max_wng', got {infeasible!r}")
    if not isinstance(looks, Directions) or not isinstance(directions, Directions):
        raise TypeError("directions and looks must be sim.geometry.Directions")
    exps = _exponents(order)
    two_d = np.ndim(order) != 0
    steering = _default_range(looks, two_d) if steering is None else steering
    coords = steering.coords(looks)
    V = _cheb_basis(coords, exps)
    freqs = check_freqs(freqs_hz)
    tf = (lambda f, d: np.asarray(head.transfer(f, d))) if transfer is None else transfer
    G = tf(freqs, directions) if G is None else np.asarray(G)
    if G.shape[:2] != (freqs.size, directions.n):
        raise ValueError(f"G must have shape (F, M, N) = ({freqs.size}, {directions.n}, N), "
                         f"got {G.shape}")
    D = np.asarray(tf(freqs, looks))
    # every prototype's desired response (beamforming.desired) in one pass: (M, I)
    B = gaussian_lobe(great_circle_angle(directions, looks), beamwidth_deg)
    X, info = solve_rlsfip(G, B, D, V, wng_db, solver, tol=tol)
    if not info["feasible"].all() and infeasible == "error":
        i = int(np.flatnonzero(~info["feasible"])[0])
        raise ValueError(
            f"no polynomial of order {order} meets WNG >= {wng_db:g} dB at every prototype "
            f"at {freqs[i]:g} Hz; lower wng_db or pass infeasible='max_wng'")
    W = info["W"]
    with np.errstate(divide="ignore"):
        wng = 10 * np.log10(np.abs(np.sum(D * W, axis=2)) ** 2 / np.sum(np.abs(W) ** 2, axis=2))
    mono = np.einsum("jk,fkn->fjn", _cheb_to_monomial(exps), X)
    return PolynomialDesign(
        coefficients=mono, exponents=exps, freqs_hz=freqs, steering=steering,
        prototypes=looks, order=order, wng_bound_db=float(wng_db), prototype_wng_db=wng,
        objective=info["objective"], mu=info["mu"], feasible=info["feasible"],
        solver=solver, design_time_s=info["time_s"], cheb_coefficients=X)
