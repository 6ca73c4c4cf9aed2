"""The rigid-sphere scattering series over arrays: coefficients, truncation, Legendre sums.

The mathematics behind :class:`sim.head.sphere.RigidSphereHead` (which places the
microphones and the sources and calls :func:`surface_response`) and
:mod:`sim.radiation.cap`; the factor for microphones off the surface is
:mod:`sim.head.sphere_radial`.

Physics
-------
Engineering time convention ``exp(+j w t)``; outgoing waves are spherical Hankel
functions of the second kind ``h_n = j_n - 1j*y_n`` (``h_0(x) = 1j*exp(-1j*x)/x``).
A delay ``tau`` multiplies by ``exp(-1j*w*tau)`` as everywhere in headroom, and all
results are normalised to the free-field pressure at the head centre, head absent.
``a`` is the radius, ``x = k*a``, ``Theta`` the angle between microphone and direction of
arrival (``cos Theta = u . v``).

Plane wave from direction ``u``: incident field ``exp(+1j*k*u.r)`` (the microphone nearer
the source leads) ``= sum_n (2n+1) j^n j_n(kr) P_n(cos Theta)``. The rigid boundary
(``dp/dr = 0`` at ``r = a``) adds the outgoing field ``-j_n'(x)/h_n'(x) h_n(kr)`` per term, so
on the surface, using the Wronskian ``j_n y_n' - j_n' y_n = 1/x^2``::

    H = sum_n (2n+1) j^n [j_n(x) - j_n'(x)/h_n'(x) h_n(x)] P_n(cos Theta)
      = sum_n (2n+1) j^n (-1j) / (x^2 h_n'(x)) P_n(cos Theta).

Low frequencies: ``H = 1 + 1.5j x cos Theta + O(x^2)`` -- unity, and a phase lead 3/2
times the free-field one ``x cos Theta`` (the rigid sphere's low-frequency ITD of
``3 a/c sin(azimuth)``, Kuhn 1977). High ``x``: ``|H| -> 2`` (+6 dB) at the microphone
facing the source.

Point source at distance ``r_s > a`` in direction ``u``: with ``e^{+jwt}``,
``exp(-jkR)/(4 pi R) = -jk/(4 pi) sum_n (2n+1) j_n(kr) h_n(k r_s) P_n``  (``r < r_s``).
Dividing by the free-field centre pressure ``exp(-jk r_s)/(4 pi r_s)`` replaces ``j^n`` of
the plane wave by the radial factor::

    R_n = -1j x_s exp(1j x_s) h_n(x_s) = h_n(x_s) / h_0(x_s),   x_s = k r_s,

so ``R_0 = 1``, ``R_1 = 1j + 1/x_s`` and ``R_n -> j^n`` as ``r_s -> inf`` (the plane-wave
result). The static limit ``k -> 0`` is *not* 1 on the surface: term by term
``(2n+1) R_n (-1j)/(x^2 h_n'(x)) -> (2n+1)/(n+1) rho^n`` with ``rho = a/r_s``, i.e. the
Neumann (rigid) Laplace solution, Kelvin image plus line image (Weiss's sphere theorem)::

    H(f=0) = 2/D - (1/rho) ln((rho - mu + D)/(1 - mu)),  D = sqrt(1 - 2 rho mu + rho^2),
    mu = cos Theta,

which is ``1 + 1.5 rho mu + O(rho^2)`` (about 1.13 at the near point for a = 8.75 cm,
r_s = 1.1 m; the free-field ratio there is r_s/(r_s - a) = 1.086). Frequencies with
``k a < 1e-10`` return this exact limit (``1`` for a plane wave).

Numerics
--------
The coefficients ``c_n = (2n+1) R_n (-1j)/(x^2 h_n'(x))`` are computed with the forward
recurrences of ratios ``h_n/h_{n-1}`` (at ``x`` and ``x_s``) and
``h_n'/h_n = h_{n-1}/h_n - (n+1)/x`` -- stable (``h_n`` is the dominant solution) and free
of the overflow of ``y_n`` at high order. They are checked against
``scipy.special.spherical_jn/spherical_yn`` in the tests. Legendre polynomials come from
the three-term recurrence over all (direction, microphone) cosines, and the sum is one
real matrix product per block of frequencies.

Truncation: per frequency, ``n_max`` is the smallest order for which the bound
``sum_{n > n_max} |c_n|`` (``|P_n| <= 1``) of the neglected tail is below
:data:`TOL` = 1e-10 (in units of the free-field centre pressure); the coefficients are
computed up to ``max(x + 8 x^(1/3) + 30, ln(1e-18)/ln(rho) + 30)`` orders (the second
only for a point source; capped at 20000 with a RuntimeWarning for a source almost
touching the sphere), far beyond that. On the study's configurations ``|H| >= 0.14``
(full 5-deg grid, 0..8 kHz, plane wave or 1.1 m), so the relative truncation error is
below 1e-9; the tests check < 1e-6 against sums with twice the orders, and 1e-8
agreement with the textbook ``j_n - j_n'/h_n' h_n`` form evaluated with scipy.
"""

from __future__ import annotations

import math
import warnings
from collections import OrderedDict

import numpy as np

from sim.head.sphere_radial import X_STATIC, radial_factors

__all__ = [
    "TOL",
    "sphere_coefficients",
    "legendre_sum",
    "legendre_polynomials",
    "series_terms",
    "static_limit",
    "surface_response",
]

#: Absolute bound on the neglected tail of the series (units of the centre pressure).
TOL = 1e-10
#: Hard cap on the number of series terms (a source almost touching the sphere).
_MAX_TERMS = 20000
#: Memory budget of one block of Legendre polynomials / coefficients, bytes.
_BLOCK_BYTES = 48 * 2**20
#: Frequencies per block of the final matrix product.
_FREQ_BLOCK = 64
#: Above this many distinct source distances the per-direction (batched) path is used.
_MAX_GROUPS = 8


# ----------------------------------------------------------------------------------
# series
# ----------------------------------------------------------------------------------
def series_terms(x_max: float, rho_max: float | None) -> int:
    """Orders to compute (0 .. n-1) so that the terms beyond are utterly negligible."""
    n = x_max + 8.0 * x_max ** (1.0 / 3.0) + 30.0
    if rho_max is not None and rho_max > 0:
        n = max(n, math.log(1e-18) / math.log(rho_max) + 30.0)
    n = int(math.ceil(n))
    if n > _MAX_TERMS:
        warnings.warn(
            f"point source at {1 / rho_max:.6g} radii is so close to the sphere that the "
            f"series would need {n} terms; truncating at {_MAX_TERMS}",
            RuntimeWarning, stacklevel=3)
        n = _MAX_TERMS
    return n


def sphere_coefficients(ka, n_terms: int, rho=None) -> np.ndarray:
    """Series coefficients ``c_n`` of the surface response, n = 0 .. n_terms-1.

    ``H = sum_n c_n P_n(cos Theta)`` with ``c_n = (2n+1) R_n (-1j)/(x^2 h_n'(x))``,
    ``x = ka``, ``R_n = j^n`` (plane wave, ``rho=None``) or ``h_n(x/rho)/h_0(x/rho)``
    (point source at ``a/rho``). See the module docstring.

    Parameters
    ----------
    ka : array_like, shape (F,)
        Non-negative ``k*a``.
    n_terms : int
        Number of orders.
    rho : array_like, shape (U,), optional
        ``a / r_s`` per source distance, each in [0, 1) (0: a plane wave).

    Returns
    -------
    ndarray, complex, shape (F, U, n_terms) (U = 1 for a plane wave)
    """
    x = np.atleast_1d(np.asarray(ka, dtype=float))[:, None]           # (F, 1)
    point = rho is not None
    rho_a = np.atleast_1d(np.asarray(rho, dtype=float))[None, :] if point else np.ones((1, 1))
    n_f, n_u = x.shape[0], rho_a.shape[1]
    static = x[:, 0] < X_STATIC
    xe = np.where(x < X_STATIC, 1.0, x)                              # avoid 1/0
    c = np.empty((n_f, n_u, n_terms), dtype=complex)
    with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
        # n = 0: B_0 = 1/(x^2 h_0'(x)) = exp(jx)/(x - j); R_0 = 1.
        t = np.broadcast_to(np.exp(1j * xe) / (xe - 1j), (n_f, n_u)).copy()  # B_n R_n
        c[:, :, 0] = -1j * t
        rh = 1j + 1.0 / xe                        # h_1/h_0 at x
        l_prev = -rh                              # h_0'/h_0 = -h_1/h_0
        if point:
            xs = xe / rho_a                       # (F, U)
            rr = 1j + 1.0 / xs                    # R_1/R_0 = h_1/h_0 at x_s
        for m in range(1, n_terms):
            lm = 1.0 / rh - (m + 1) / xe          # h_m'/h_m
            t = t * (l_prev / (rh * lm)) * (rr if point else 1j)
            c[:, :, m] = (2 * m + 1) * (-1j) * t
            rh = (2 * m + 1) / xe - 1.0 / rh      # h_{m+1}/h_m
            if point:
                rr = (2 * m + 1) / xs - 1.0 / rr
            l_prev = lm
    if np.any(static):
        if point:
            n = np.arange(n_terms)
            c[static] = ((2 * n + 1) / (n + 1))[None, :] * rho_a[0][:, None] ** n[None, :]
        else:
            c[static] = 0.0
            c[static, :, 0] = 1.0
    c[~np.isfinite(c)] = 0.0                      # underflowed 0 * inf products
    return c


def _orders_needed(c: np.ndarray, tol: float = TOL) -> np.ndarray:
    """Per frequency, the number of leading orders whose neglected tail is <= tol."""
    mag = np.abs(c).max(axis=1)                                   # (F, n)
    tail = np.cumsum(mag[:, ::-1], axis=1)[:, ::-1]               # tail[m] = sum_{k>=m}
    ok = tail <= tol                                              # orders m.. negligible
    first = np.where(ok.any(axis=1), ok.argmax(axis=1), c.shape[-1])
    if np.any(mag[:, -1] > tol * 1e-3):
        warnings.warn("sphere series may not have converged (last term "
                      f"{mag[:, -1].max():.3g})", RuntimeWarning, stacklevel=3)
    return np.maximum(first, 1)


def legendre_polynomials(mu: np.ndarray, n_terms: int) -> np.ndarray:
    """P_0 .. P_{n_terms-1} at ``mu`` (any shape), shape (n_terms,) + mu.shape."""
    p = np.empty((n_terms,) + mu.shape)
    p[0] = 1.0
    if n_terms > 1:
        p[1] = mu
    for n in range(1, n_terms - 1):
        p[n + 1] = ((2 * n + 1) * mu * p[n] - n * p[n - 1]) / (n + 1)
    return p


def legendre_sum(coeffs: np.ndarray, mu) -> np.ndarray:
    """``sum_n coeffs[f, n] P_n(mu)`` for shared coefficients, shape (F,) + mu.shape."""
    mu = np.asarray(mu, dtype=float)
    p = legendre_polynomials(mu.ravel(), coeffs.shape[1])
    out = coeffs.real @ p + 1j * (coeffs.imag @ p)
    return out.reshape((coeffs.shape[0],) + mu.shape)


def static_limit(mu, rho) -> np.ndarray:
    """Exact f -> 0 surface response to a point source at ``a/rho`` (closed form).

    ``2/D - ln((rho - mu + D)/(1 - mu))/rho`` with ``D = sqrt(1 - 2 rho mu + rho^2)``,
    written without the removable 0/0 at ``mu = 1``.
    """
    mu = np.asarray(mu, dtype=float)
    rho = np.asarray(rho, dtype=float)
    d = np.sqrt(1 - 2 * rho * mu + rho ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        arg = np.where(mu < 0, (rho - mu + d) / (1 - mu), (1 + mu) / (d - rho + mu))
    return 2 / d - np.log(arg) / rho


#: Memos of the coefficients and of the radial factors (a few entries each: a chunk of
#: per-direction coefficients can take :data:`_BLOCK_BYTES`).
_COEFF_MEMO: OrderedDict = OrderedDict()
_RADIAL_MEMO: OrderedDict = OrderedDict()
_MEMO_SIZE = 8


def _memoised(memo: OrderedDict, key, compute):
    """``compute()``, kept for the last :data:`_MEMO_SIZE` keys: a rotating head (and
    every design of a study) asks for the same frequencies and distances again and again
    (only the cosines change), and the radial series is most of the cost."""
    hit = memo.get(key)
    if hit is None:
        hit = memo[key] = compute()
        if len(memo) > _MEMO_SIZE:
            memo.popitem(last=False)
    else:
        memo.move_to_end(key)
    return hit


def _coefficients(x, n_terms, rho):
    """:func:`sphere_coefficients` and :func:`_orders_needed`, memoised on the inputs."""
    def compute():
        c = sphere_coefficients(x, n_terms, rho)
        return c, _orders_needed(c)

    key = (x.tobytes(), int(n_terms), None if rho is None else np.asarray(rho).tobytes())
    return _memoised(_COEFF_MEMO, key, compute)


def _radial(x, n_terms, ratio):
    """:func:`sim.head.sphere_radial.radial_factors` for at least ``n_terms`` orders,
    memoised on the inputs; the orders are rounded up to a multiple of 64 so that calls
    with different source distances (the room's image sources) share one entry."""
    n = -(-int(n_terms) // 64) * 64
    key = (x.tobytes(), n, ratio.tobytes())
    return _memoised(_RADIAL_MEMO, key, lambda: radial_factors(x, n, ratio))


def _sum_block(cb: np.ndarray, p: np.ndarray, g: np.ndarray | None) -> np.ndarray:
    """``sum_n cb[f, n] g[f, n, i] P_n[n, m, i]`` -> (Fb, Mc, N); ``g`` None: all ones.

    ``cb`` (Fb, nb) complex, ``p`` (nb, Mc, N), ``g`` (Fb, nb, N) real or None."""
    nb, n_dir, n_mic = p.shape
    if g is None:
        flat = p.reshape(nb, -1)
        return (cb.real @ flat + 1j * (cb.imag @ flat)).reshape(-1, n_dir, n_mic)
    out = np.empty((cb.shape[0], n_dir, n_mic), dtype=complex)
    for i in range(n_mic):                    # the radial factor differs per microphone
        ci = cb * g[:, :, i]
        out[:, :, i] = ci.real @ p[:, :, i] + 1j * (ci.imag @ p[:, :, i])
    return out


def _needed(c: np.ndarray, need: np.ndarray, g: np.ndarray | None) -> np.ndarray:
    """Orders needed with the microphones' radial factors (``g`` (F, n, N)) included."""
    if g is None:
        return need
    return _orders_needed(c * np.abs(g[:, None, :c.shape[-1]]).max(axis=-1))


def surface_response(x: np.ndarray, mu: np.ndarray, rho: np.ndarray | None,
                      ratio: np.ndarray | None = None) -> np.ndarray:
    """H for ka values ``x`` (F,), cosines ``mu`` (M, N), rho None or (M,). (F, M, N).

    ``ratio`` (N,): microphone radius over sphere radius (>= 1; None: on the surface),
    through the radial factors of :mod:`sim.head.sphere_radial`."""
    n_f = x.size
    n_dir, n_mic = mu.shape
    out = np.empty((n_f, n_dir, n_mic), dtype=complex)
    if n_dir == 0 or n_f == 0:
        return out
    t_max = 1.0 if ratio is None else float(ratio.max())
    x_max = float(x.max()) * t_max           # the series converges like that of k r_max
    g = None
    if ratio is not None:
        g = _radial(x, series_terms(x_max, None if rho is None else float(rho.max()) * t_max),
                    ratio)
    if rho is None:
        groups = [(None, np.arange(n_dir))]
    else:
        uniq, inv = np.unique(rho, return_inverse=True)
        if uniq.size > _MAX_GROUPS:
            _per_direction(out, x, x_max, mu, rho, t_max, g)
            return out
        groups = [(uniq[i:i + 1], np.flatnonzero(inv == i)) for i in range(uniq.size)]
    for rho_g, idx in groups:
        nt = series_terms(x_max, None if rho_g is None else float(rho_g[0]) * t_max)
        c, need = _coefficients(x, nt, rho_g)
        need = _needed(c, need, g)
        c = c[:, 0, :]                                         # (F, nt)
        n_use = int(need.max())
        step = max(1, _BLOCK_BYTES // (8 * n_use * n_mic))   # directions per chunk
        for s in range(0, idx.size, step):
            sel = idx[s:s + step]
            p = legendre_polynomials(mu[sel], n_use)                      # (n_use, Mc, N)
            for f0 in range(0, n_f, _FREQ_BLOCK):
                fb = slice(f0, f0 + _FREQ_BLOCK)
                nb = int(need[fb].max())
                out[fb, sel] = _sum_block(c[fb, :nb], p[:nb],
                                          None if g is None else g[fb, :nb])
    return out


def _per_direction(out, x, x_max, mu, rho, t_max, g) -> None:
    """Many distinct distances: per-direction coefficients, batched matrix products."""
    n_f, n_dir, n_mic = out.shape
    nt_all = series_terms(x_max, float(rho.max()) * t_max)
    step = max(1, _BLOCK_BYTES // (16 * n_f * nt_all))
    for s in range(0, n_dir, step):
        sel = np.arange(s, min(s + step, n_dir))
        nt = series_terms(x_max, float(rho[sel].max()) * t_max)
        c, need = _coefficients(x, nt, rho[sel])                 # (F, Mc, nt)
        n_use = int(_needed(c, need, g).max())
        p = legendre_polynomials(mu[sel], n_use).transpose(1, 0, 2)         # (Mc, n, N)
        ct = c[:, :, :n_use].transpose(1, 0, 2)                  # (Mc, F, n)
        if g is None:
            res = np.matmul(ct.real, p) + 1j * np.matmul(ct.imag, p)  # (Mc, F, N)
        else:
            res = np.empty((sel.size, n_f, n_mic), dtype=complex)
            for i in range(n_mic):
                ci = ct * g[None, :, :n_use, i]
                res[:, :, i] = (np.matmul(ci.real, p[:, :, i:i + 1])
                                + 1j * np.matmul(ci.imag, p[:, :, i:i + 1]))[..., 0]
        out[:, sel] = res.transpose(1, 0, 2)


# ----------------------------------------------------------------------------------
# the head model
