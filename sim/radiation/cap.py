"""A vibrating spherical cap on a rigid sphere: exact far-field directivity.

The classic model of a closed-box loudspeaker (the driver is the cap, the box the
sphere) and of a talker (the mouth on the head). The series is the head's
(:mod:`sim.head.sphere_series`): same time convention ``exp(+j w t)``, outgoing spherical
Hankel functions of the second kind ``h_n``, same recurrences.

Physics
-------
A sphere of radius ``a`` whose surface moves radially with velocity ``v0`` on the
cap ``theta < alpha`` around its axis and is rigid elsewhere. The surface velocity
``v(theta) = sum_n V_n P_n(cos theta)`` has the Legendre coefficients::

    V_n = (2n+1)/2 v0 int_{cos alpha}^1 P_n(mu) dmu
        = v0/2 [P_{n-1}(cos alpha) - P_{n+1}(cos alpha)]    (n >= 1),
    V_0 = v0 (1 - cos alpha)/2.

The outgoing field ``p = sum_n A_n h_n(kr) P_n`` with ``dp/dr = -j w rho v`` at
``r = a`` gives ``A_n = -j rho c V_n / h_n'(ka)``, and with
``h_n(x) -> j^(n+1) exp(-jx)/x`` the far field is::

    p(r, theta) -> rho c exp(-jkr)/(kr) sum_n V_n j^n / h_n'(ka) P_n(cos theta).

The head's plane-wave series coefficients are
``c_n = (2n+1) j^n (-j) / (x^2 h_n'(x))`` (:func:`sim.head.sphere_series.sphere_coefficients`),
so ``j^n / h_n'(ka) = j x^2 c_n / (2n+1)`` and, dropping the common factor,
the pattern normalised to its on-axis value (``P_n(1) = 1``) is::

    D(theta, f) = sum_n b_n P_n(cos theta) / sum_n b_n,
    b_n = c_n int_{cos alpha}^1 P_n(mu) dmu.

This is reciprocity: the far-field pattern is the rigid sphere's surface response to a
plane wave from ``theta``, averaged over the cap (tested against
:class:`sim.head.RigidSphereHead` in ``tests/test_radiation.py``). ``D`` is complex:
its phase is the arrival time relative to the on-axis one (the cap sits ``a`` in
front of the centre, the reference point of the source).

Limits
------
* ``ka -> 0``: only ``n = 0`` survives (``c_n = O(x^n)``), ``D -> 1``:
  omnidirectional (:func:`sim.head.sphere_series.sphere_coefficients` returns the exact
  static coefficients below ``ka = 1e-10``).
* ``alpha = 180 deg`` (the whole sphere pulsates): ``b_n = 0`` for ``n >= 1``,
  ``D = 1`` at every frequency.
* ``ka -> inf`` (geometrical acoustics): the radiation resistance tends to ``rho c``
  (power ``rho c v0^2/2`` times the cap area ``2 pi a^2 (1 - cos alpha)``) and every
  direction inside the cone ``theta < alpha`` receives the locally spherical wave
  ``rho c v0 a / r``; hence ``Q -> 2 / (1 - cos alpha)``
  (:meth:`SphericalCap.asymptotic_q`), approached with an edge-diffraction ripple.

Directivity factor
------------------
``Q(f) = 4 pi |D(0)|^2 / int |D|^2 dOmega = 2 / int_{-1}^{1} |D(mu)|^2 dmu`` (on-axis
intensity over the mean intensity), by Gauss-Legendre quadrature with as many nodes as
series terms (``|D|^2`` is a polynomial of degree ``2 (n - 1)``: exact);
``DI = 10 log10 Q``.

Presets (:data:`CAP_PRESETS`)
-----------------------------
* ``loudspeaker``: a driver of radius 0.05 m (0.1 m diameter) in a closed box,
  modelled as a sphere of radius 0.12 m (a box of about 7 litres has the volume of
  that sphere), cap half-angle ``asin(0.05 / 0.12)``, i.e. 25 deg.
* ``talker``: the mouth on a head-sized sphere (0.0875 m, the default head's
  radius), cap half-angle 10 deg, i.e. an opening of radius 1.5 cm (about 7 cm^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.checks import check_freqs, positive_number
from sim.geometry import SPEED_OF_SOUND
from sim.head.sphere_series import (
    legendre_polynomials,
    legendre_sum,
    series_terms,
    sphere_coefficients,
)

__all__ = ["SphericalCap", "CAP_PRESETS", "cap_preset"]

#: name -> (sphere radius / m, cap half-angle / deg); see the module docstring.
CAP_PRESETS = {"loudspeaker": (0.12, 25.0), "talker": (0.0875, 10.0)}


@dataclass(frozen=True)
class SphericalCap:
    """A cap of half-angle ``half_angle_deg`` vibrating on a rigid sphere of radius
    ``radius_m`` (see the module docstring). The axis is the cap's centre direction."""

    radius_m: float
    half_angle_deg: float
    c: float = SPEED_OF_SOUND

    def __post_init__(self):
        positive_number(self.radius_m, "radius_m", "m")
        if self.radius_m > 10.0:
            raise ValueError(f"radius_m must be at most 10 m (a source's size), "
                             f"got {self.radius_m!r}")
        a = self.half_angle_deg
        if not (isinstance(a, (int, float)) and math.isfinite(a) and 0 < a <= 180):
            raise ValueError(f"half_angle_deg must lie in (0, 180] degrees, got {a!r}")
        positive_number(self.c, "c", "m/s")

    @property
    def cos_alpha(self) -> float:
        return math.cos(math.radians(self.half_angle_deg))

    def asymptotic_q(self) -> float:
        """High-frequency limit of Q: 4 pi over the cap's solid angle, 2/(1 - cos alpha)."""
        return 2.0 / (1.0 - self.cos_alpha)

    def ka(self, freqs_hz) -> np.ndarray:
        """``k a`` for frequencies (F,) in Hz."""
        return 2 * np.pi * check_freqs(freqs_hz) * self.radius_m / self.c

    def coefficients(self, freqs_hz) -> np.ndarray:
        """Normalised Legendre coefficients ``b_n / sum_m b_m`` of the pattern, (F, n)."""
        x = self.ka(freqs_hz)
        n = series_terms(float(x.max()) if x.size else 0.0, None)
        c = sphere_coefficients(x, n)[:, 0, :]                      # (F, n)
        p = legendre_polynomials(np.array([self.cos_alpha]), n + 1)[:, 0]      # P_0 .. P_n
        integral = np.empty(n)                                      # int_{cos a}^1 P_n
        integral[0] = 1.0 - self.cos_alpha
        pm = np.concatenate([[1.0], p[:-2]])                        # P_{n-1}, n >= 1
        integral[1:] = (pm[1:] - p[2:]) / (2 * np.arange(1, n) + 1)
        b = c * integral[None, :]
        return b / b.sum(axis=1, keepdims=True)

    def pattern(self, freqs_hz, cos_angle) -> np.ndarray:
        """Far-field pattern ``D`` relative to on-axis, (F,) + cos_angle.shape, complex.

        ``cos_angle``: cosines of the angles between the axis and the emission
        directions (clipped to [-1, 1])."""
        mu = np.clip(np.asarray(cos_angle, dtype=float), -1.0, 1.0)
        return legendre_sum(self.coefficients(freqs_hz), mu)

    def directivity_factor(self, freqs_hz) -> np.ndarray:
        """Q(f) by Gauss-Legendre quadrature of ``|D|^2`` over the sphere, (F,)."""
        b = self.coefficients(freqs_hz)
        mu, w = np.polynomial.legendre.leggauss(b.shape[1] + 1)
        d = legendre_sum(b, mu)                                     # (F, n_q)
        return 2.0 / (np.abs(d) ** 2 @ w)

    def directivity_index_db(self, freqs_hz) -> np.ndarray:
        """DI(f) = 10 log10 Q(f) in dB, (F,)."""
        return 10 * np.log10(self.directivity_factor(freqs_hz))


def cap_preset(name: str, **overrides) -> SphericalCap:
    """The :data:`CAP_PRESETS` cap ``name`` (``radius_m`` / ``half_angle_deg``
    overridable)."""
    if name not in CAP_PRESETS:
        raise ValueError(f"cap preset must be one of {list(CAP_PRESETS)}, got {name!r}")
    r, a = CAP_PRESETS[name]
    return SphericalCap(overrides.pop("radius_m", r), overrides.pop("half_angle_deg", a),
                        **overrides)
