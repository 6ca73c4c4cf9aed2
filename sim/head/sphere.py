"""A rigid spherical head with microphones on its surface (exact scattering series).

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

Cost: the (513 frequencies, 2522 directions, 12 mics) set takes about 0.2-0.7 s and
0.4 GB peak on one core (one distance or plane waves); with a different distance per
direction about 2 s. ``distance=np.inf`` (also per entry) means a plane wave, so a
point-source head can still be asked for plane waves; ``dataclasses.replace(head,
source_distance=None)`` makes a plane-wave copy.
"""

from __future__ import annotations

import math
import warnings
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from sim.checks import check_freqs, positive_number
from sim.geometry import SPEED_OF_SOUND, Directions
from sim.head.base import check_distance
from sim.head.sphere_radial import radial_factors

__all__ = [
    "DEFAULT_RADIUS",
    "DEFAULT_SOURCE_DISTANCE",
    "DEFAULT_MIC_DEG",
    "DEFAULT_LAYOUT",
    "TOL",
    "RigidSphereHead",
    "default_head",
    "nao_like_head",
    "default_mic_directions",
    "sphere_coefficients",
    "legendre_sum",
    "legendre_polynomials",
    "series_terms",
    "static_limit",
]

#: Head radius of the invented heads (``nao_like``, ``mic_directions_deg``), m (average
#: adult / NAO-sized head); a measured layout has its fitted radius.
DEFAULT_RADIUS = 0.0875
#: The named layout (:data:`sim.head.factory.HEAD_LAYOUTS`) of :func:`default_head`.
DEFAULT_LAYOUT = "ears"
#: Source distance of the study's measurements, m.
DEFAULT_SOURCE_DISTANCE = 1.1
#: Absolute bound on the neglected tail of the series (units of the centre pressure).
TOL = 1e-10
#: Below this k*a the exact static limit is returned (the error is O(k*a)).
_X_STATIC = 1e-10
#: Hard cap on the number of series terms (a source almost touching the sphere).
_MAX_TERMS = 20000
#: Memory budget of one block of Legendre polynomials / coefficients, bytes.
_BLOCK_BYTES = 48 * 2**20
#: Frequencies per block of the final matrix product.
_FREQ_BLOCK = 64
#: Above this many distinct source distances the per-direction (batched) path is used.
_MAX_GROUPS = 8

#: The invented microphone layout ``nao_like``, (azimuth phi, polar angle theta) in degrees, see
#: :func:`nao_like_head`.
DEFAULT_MIC_DEG = np.array([
    (90.0, 85.0),    # 0  forehead centre: the frontmost microphone
    (60.0, 70.0),    # 1  front right, upper
    (125.0, 65.0),   # 2  front left, upper
    (150.0, 95.0),   # 3  left temple, slightly below the horizontal plane
    (180.0, 75.0),   # 4  left side, above the ear
    (205.0, 108.0),  # 5  left side behind the ear, lower
    (165.0, 40.0),   # 6  left top
    (235.0, 62.0),   # 7  left back, upper
    (20.0, 88.0),    # 8  right side, front
    (325.0, 65.0),   # 9  right back, upper
    (270.0, 35.0),   # 10 back of the crown
    (105.0, 18.0),   # 11 crown, slightly forward and left
])
DEFAULT_MIC_DEG.setflags(write=False)


def default_mic_directions() -> Directions:
    """The 12 directions of :data:`DEFAULT_MIC_DEG` as :class:`Directions`."""
    return Directions.from_degrees(DEFAULT_MIC_DEG[:, 0], DEFAULT_MIC_DEG[:, 1])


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
    static = x[:, 0] < _X_STATIC
    xe = np.where(x < _X_STATIC, 1.0, x)                              # avoid 1/0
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


def _surface_response(x: np.ndarray, mu: np.ndarray, rho: np.ndarray | None,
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
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RigidSphereHead:
    """Microphones on the surface of a rigid sphere (exact scattering series).

    Parameters
    ----------
    radius : float
        Sphere radius in metres (> 0).
    mic_directions : Directions
        Directions of the N microphones from the centre (default: the 12 of
        :data:`DEFAULT_MIC_DEG`).
    source_distance : float, optional
        Default source distance from the centre in metres (> radius and > every
        microphone radius); ``None`` (or ``np.inf``): plane waves.
    c : float
        Speed of sound, m/s.
    mic_radii : array_like, shape (N,), optional
        Each microphone's distance from the centre in metres, each >= ``radius``: the
        exact field at that radius (:mod:`sim.head.sphere_radial`). ``None``: every
        microphone on the surface.
    layout : str
        Where the layout comes from (for :meth:`describe`), e.g. ``"nao_like"`` or a
        positions file with its fit.

    Attributes
    ----------
    mic_positions, mic_positions_m : ndarray, shape (N, 3)
        ``mic_radii * mic_directions.vectors`` (``radius`` on the surface), head frame,
        metres.

    Examples
    --------
    >>> import numpy as np
    >>> from sim.geometry import Directions
    >>> head = RigidSphereHead(0.0875, Directions.from_degrees([90, 270], [90, 90]))
    >>> H = head.transfer([0.0, 1000.0], Directions.from_degrees([90], [90]))
    >>> H.shape, np.allclose(H[0], 1)
    ((2, 1, 2), True)
    """

    radius: float = DEFAULT_RADIUS
    mic_directions: Directions = field(default_factory=default_mic_directions)
    source_distance: float | None = None
    c: float = SPEED_OF_SOUND
    # not in repr: repr(head) of the surface heads stays as before (reports keep it);
    # describe() names both
    mic_radii: np.ndarray | None = field(default=None, repr=False)
    layout: str = field(default="", repr=False)
    mic_positions: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        r = positive_number(self.radius, "radius", "m")
        object.__setattr__(self, "radius", r)
        if not isinstance(self.mic_directions, Directions):
            raise ValueError("mic_directions must be a sim.geometry.Directions "
                             f"(use RigidSphereHead.from_positions for positions), got "
                             f"{type(self.mic_directions).__name__}")
        if self.mic_directions.n < 1:
            raise ValueError("a head needs at least one microphone")
        c = float(self.c)
        if not np.isfinite(c) or c <= 0:
            raise ValueError(f"speed of sound c must be finite and > 0, got {self.c!r}")
        object.__setattr__(self, "c", c)
        radii = self._check_radii(r)
        if self.source_distance is not None and np.isposinf(self.source_distance):
            object.__setattr__(self, "source_distance", None)
        if self.source_distance is not None:
            d = check_distance(self.source_distance, 1, minimum=self.outer_radius)
            object.__setattr__(self, "source_distance", float(d[0]))
        pos = (r if radii is None else radii[:, None]) * self.mic_directions.vectors
        pos.setflags(write=False)
        object.__setattr__(self, "mic_positions", pos)

    def _check_radii(self, r: float) -> np.ndarray | None:
        """The microphone radii as a read-only (N,) array (None: on the surface)."""
        if self.mic_radii is None:
            return None
        radii = np.array(self.mic_radii, dtype=float).reshape(-1)
        if radii.shape != (self.mic_directions.n,):
            raise ValueError(f"mic_radii must have one radius per microphone "
                             f"({self.mic_directions.n}), got shape {radii.shape}")
        if not np.all(np.isfinite(radii)) or np.any(radii < r * (1 - 1e-12)):
            i = int(np.argmin(np.where(np.isfinite(radii), radii, -np.inf)))
            raise ValueError(f"mic_radii: microphone {i} at {radii[i]:g} m is inside the "
                             f"sphere of radius {r:g} m (the series holds for r >= radius)")
        radii = np.maximum(radii, r)
        radii.setflags(write=False)
        object.__setattr__(self, "mic_radii", radii)
        return radii

    @property
    def outer_radius(self) -> float:
        """Largest distance of a microphone (or the surface) from the centre, m."""
        return self.radius if self.mic_radii is None else float(np.max(self.mic_radii))

    @property
    def mic_positions_m(self) -> np.ndarray:
        """Microphone positions (N, 3) in the head frame, metres."""
        return self.mic_positions

    def describe(self) -> str:
        """One line for reports: radius, microphones, placement, layout, distance."""
        where = ("on the surface" if self.mic_radii is None else
                 f"at their own radii {1e3 * self.mic_radii.min():.1f}.."
                 f"{1e3 * self.mic_radii.max():.1f} mm")
        src = ("plane waves" if self.source_distance is None
               else f"designed for a source at {self.source_distance:g} m")
        name = f" ({self.layout})" if self.layout else ""
        return (f"rigid sphere, radius {1e3 * self.radius:.1f} mm, {self.n_mics} "
                f"microphones{name} {where}, {src}")

    @classmethod
    def from_positions(cls, positions, radius: float | None = DEFAULT_RADIUS,
                       source_distance: float | None = None,
                       c: float = SPEED_OF_SOUND, rtol: float = 1e-6) -> "RigidSphereHead":
        """A head from (N, 3) microphone positions in metres, which must lie on the sphere.

        ``radius=None`` takes the radius from the first microphone. Raises ValueError
        naming the first microphone whose distance from the centre differs from the
        radius by more than ``rtol`` (relative).
        """
        pos = np.atleast_2d(np.asarray(positions, dtype=float))
        if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 1:
            raise ValueError(f"positions must have shape (N, 3), got {pos.shape}")
        if not np.all(np.isfinite(pos)):
            raise ValueError("positions must be finite")
        norms = np.linalg.norm(pos, axis=1)
        r = positive_number(norms[0] if radius is None else radius, "radius", "m")
        bad = np.flatnonzero(np.abs(norms - r) > rtol * r)
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"microphone {i} at {pos[i].tolist()} is {norms[i]:.9g} m from the centre, "
                f"not on the sphere of radius {r:.9g} m (tolerance {rtol:g} relative)"
                + (f"; {bad.size - 1} more off the sphere" if bad.size > 1 else ""))
        return cls(r, Directions.from_vectors(pos), source_distance, c)

    @property
    def n_mics(self) -> int:
        """Number of microphones N."""
        return self.mic_directions.n

    def transfer(self, freqs_hz, directions: Directions, distance=None) -> np.ndarray:
        """Complex transfer functions on the surface, shape (F, M, N).

        Parameters
        ----------
        freqs_hz : array_like, shape (F,)
            Frequencies in Hz, >= 0 (f = 0 gives the exact static limit).
        directions : Directions
            M directions of arrival (from the head towards the source).
        distance : float or array_like of shape (M,), optional
            Source distance(s) from the centre in metres, each > :attr:`outer_radius`;
            ``np.inf`` (also per entry) means a plane wave. ``None``:
            ``self.source_distance`` (``None`` there means plane waves).

        Returns
        -------
        ndarray, complex, shape (F, M, N)
            Surface pressure over the free-field pressure at the centre (head absent).
        """
        f = check_freqs(freqs_hz)
        if not isinstance(directions, Directions):
            raise ValueError("directions must be a sim.geometry.Directions")
        if distance is None:
            distance = self.source_distance
        rho = None
        if distance is not None:
            d = np.asarray(distance, dtype=float)
            plane = np.isposinf(d)
            if np.all(plane):
                d = None                              # all plane waves
            else:
                d = np.where(plane, 2.0 * self.outer_radius, d)  # placeholder, checked below
            r = check_distance(d, directions.n, minimum=self.outer_radius)
            if r is not None:
                rho = np.where(np.broadcast_to(plane, r.shape), 0.0, self.radius / r)
        mu = np.clip(directions.vectors @ self.mic_directions.vectors.T, -1.0, 1.0)
        x = 2 * np.pi * f * self.radius / self.c
        ratio = None if self.mic_radii is None else self.mic_radii / self.radius
        return _surface_response(x, mu, rho, ratio)


def nao_like_head(radius: float = DEFAULT_RADIUS,
                  source_distance: float | None = DEFAULT_SOURCE_DISTANCE) -> RigidSphereHead:
    """The invented 12-microphone head (layout ``nao_like``), point source at 1.1 m.

    Radius 0.0875 m; the study measured its robot head at 1.1 m, hence
    ``source_distance = 1.1``. Microphones sit on the upper and side parts of the head
    (none below theta = 110 deg, i.e. no chin/neck microphones), irregularly, with more
    on the left (-x, phi near 180) than on the right. Microphone 0 is the frontmost.

    ===  =========  ===========  ===================================
    mic  phi (deg)  theta (deg)  place
    ===  =========  ===========  ===================================
    0     90         85          forehead centre (frontmost)
    1     60         70          front right, upper
    2    125         65          front left, upper
    3    150         95          left temple, slightly low
    4    180         75          left side, above the ear (leftmost)
    5    205        108          left, behind the ear, lower
    6    165         40          left top
    7    235         62          left back, upper
    8     20         88          right side, front
    9    325         65          right back, upper
    10   270         35          back of the crown
    11   105         18          crown, slightly forward and left
    ===  =========  ===========  ===================================

    Seven microphones have x < 0 (left), three x > 0 (right), two lie near x = 0.
    """
    return RigidSphereHead(radius, default_mic_directions(), source_distance,
                           layout="nao_like")


def default_head() -> RigidSphereHead:
    """The default head: the named layout :data:`DEFAULT_LAYOUT` of
    :data:`sim.head.factory.HEAD_LAYOUTS` (``ears``: the study's array, a sphere fitted to
    the EARS head's positions; its frontmost, reference microphone is index 1, LOCATA's
    microphone 2). The old default is :func:`nao_like_head`.

    Raises ValueError (one line naming the positions file) where the layout's file is
    absent or unreadable."""
    from sim.head.factory import layout_head  # the factory builds on this module

    try:
        return layout_head(DEFAULT_LAYOUT)
    except ValueError as exc:
        raise ValueError(f"the default head (layout {DEFAULT_LAYOUT}): "
                         f"{str(exc).splitlines()[0]}; build nao_like_head() or give "
                         f"head.layout: nao_like instead") from None
