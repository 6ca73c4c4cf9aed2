"""Microphones off the surface of a rigid sphere: the radial factor of the series.

Physics
-------
Outside a rigid sphere of radius ``a`` (``r >= a``, and ``r < r_s`` for a point source at
``r_s``) the total field of order ``n`` has the radial function
``b_n(kr) = j_n(kr) - j_n'(ka)/h_n'(ka) h_n(kr)`` (see :mod:`sim.head.sphere_series` for the
conventions). On the surface ``b_n(ka) = -1j/(x^2 h_n'(x))`` (``x = ka``), so the response
at radius ``r = t a`` is the surface series with each coefficient multiplied by::

    g_n(x, t) = b_n(t x) / b_n(x) = x^2 [j_n(t x) y_n'(x) - j_n'(x) y_n(t x)]

(the imaginary parts cancel: ``g_n`` is real), with ``g_n(x, 1) = 1`` by the Wronskian
``j_n y_n' - j_n' y_n = 1/x^2``. The factor depends on the frequency, the order and the
microphone's radius only, not on the source, so plane waves and point sources share it.

For ``n >> t x`` (and in the static limit ``x -> 0``) the leading terms of ``j_n`` and
``y_n`` give the exterior Neumann (Laplace) solution
``g_n -> [(n + 1) t^n + n t^-(n+1)] / (2n + 1)``. It is used wherever ``y_n(x)`` would
overflow (orders far beyond the ones that matter: there the terms are negligible), and at
``x < 1e-10``.
"""

from __future__ import annotations

import numpy as np
from scipy.special import spherical_jn, spherical_yn

__all__ = ["radial_factors", "static_radial_factors"]

#: Below this ``x = ka`` the static factor is exact to O(x^2).
X_STATIC = 1e-10
#: Above this ``|y_n(x)|`` the leading-order (static) form replaces the Bessel products.
_Y_OVERFLOW = 1e250
#: Finite cap of the factor (orders this large are beyond every truncation).
_G_MAX = 1e300


def static_radial_factors(n: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``[(n + 1) t^n + n t^-(n+1)] / (2n + 1)``, broadcast over ``n`` and ``t`` (>= 1)."""
    n = np.asarray(n, dtype=float)
    t = np.asarray(t, dtype=float)
    with np.errstate(over="ignore"):
        g = ((n + 1) * t ** n + n * t ** (-(n + 1))) / (2 * n + 1)
    return np.minimum(g, _G_MAX)               # t^n overflows only at orders never summed


def radial_factors(ka, n_terms: int, ratio) -> np.ndarray:
    """``g_n(x, t)``: response at radius ``t a`` over the surface response, per order.

    Parameters
    ----------
    ka : array_like, shape (F,)
        Non-negative ``k a``.
    n_terms : int
        Orders n = 0 .. n_terms-1.
    ratio : array_like, shape (N,)
        Microphone radius over sphere radius, ``t = r / a >= 1``.

    Returns
    -------
    ndarray, float, shape (F, n_terms, N)
    """
    x = np.atleast_1d(np.asarray(ka, dtype=float))[:, None, None]
    t = np.atleast_1d(np.asarray(ratio, dtype=float))[None, None, :]
    if np.any(t < 1.0):
        raise ValueError(f"microphone radius below the sphere radius (r/a = {t.min():.6g}); "
                         "the series outside a rigid sphere needs r >= a")
    n = np.arange(n_terms)[None, :, None]
    static = static_radial_factors(n, t)
    xe = np.where(x < X_STATIC, 1.0, x)                 # the static rows are replaced below
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        y_x = spherical_yn(n, xe)
        g = xe ** 2 * (spherical_jn(n, t * xe) * spherical_yn(n, xe, True)
                       - spherical_jn(n, xe, True) * spherical_yn(n, t * xe))
    use = np.isfinite(g) & (np.abs(y_x) < _Y_OVERFLOW) & (x >= X_STATIC)
    return np.where(use, g, static)
