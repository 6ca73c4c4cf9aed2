"""Desired (target) beampattern of the RLSFI design.

The RLSFI design (Barfuss et al., HSCMA 2017) fits the beampattern ``B = G w`` to a
real, frequency-independent desired response ``b`` sampled on the design grid. This
module defines that response.

Shape: a Gaussian in the great-circle angle
-------------------------------------------
With ``alpha`` the great-circle angle (rad) between a grid direction and the look
direction and ``alpha_3 = beamwidth / 2``,

.. math::  b(\\alpha) = \\exp\\left(-\\frac{\\ln 2}{2} \\, (\\alpha / \\alpha_3)^2\\right),

so ``b = 1`` on axis and ``b = 1/sqrt(2)`` (-3 dB) exactly at half the beamwidth off
axis; it is -20 dB at ``2.58 * alpha_3`` and below -40 dB beyond ``3.65 * alpha_3``
(36.5 deg for the default 20 deg beamwidth).

Why a Gaussian rather than a raised-cosine lobe clipped to zero beyond a null angle:
a head array can only synthesise spatially band-limited patterns (spherical-harmonic
order of roughly ``k r``). A clipped lobe has a discontinuous derivative at its null
angle, whose spherical-harmonic spectrum decays slowly, so part of the least-squares
effort would go into approximating an edge that no array can reproduce. The Gaussian is
infinitely smooth, rotationally symmetric about the look direction, has a single
parameter (the -3 dB width, which is the parameter the study quotes) and its spectrum
decays fastest of the usual lobe shapes. Its tail is numerically zero well away from the
look direction, so it acts as a "zero outside the main lobe" target as well.
"""

from __future__ import annotations

import numpy as np

from sim.geometry import Directions, great_circle_angle

__all__ = ["desired_response", "gaussian_lobe"]


def gaussian_lobe(angle_rad, beamwidth_deg: float = 20.0) -> np.ndarray:
    """The Gaussian lobe as a function of the off-axis angle.

    Parameters
    ----------
    angle_rad : array_like
        Great-circle angle from the look direction, radians (any shape).
    beamwidth_deg : float
        Full -3 dB beamwidth in degrees (0 < beamwidth_deg <= 360).

    Returns
    -------
    ndarray, float, same shape as ``angle_rad``
        ``exp(-ln2/2 (angle / (beamwidth/2))^2)``, in (0, 1].
    """
    bw = float(beamwidth_deg)
    if not np.isfinite(bw) or bw <= 0 or bw > 360:
        raise ValueError(f"beamwidth_deg must lie in (0, 360] deg, got {beamwidth_deg}")
    half = np.deg2rad(bw) / 2.0
    a = np.asarray(angle_rad, dtype=float)
    return np.exp(-0.5 * np.log(2.0) * (a / half) ** 2)


def desired_response(directions: Directions, look: Directions,
                     beamwidth_deg: float = 20.0) -> np.ndarray:
    """Desired beampattern magnitude on a set of directions.

    Parameters
    ----------
    directions : Directions
        The M design directions.
    look : Directions
        The look direction, a ``Directions`` of length 1 (use
        ``Directions.from_degrees(phi_deg, theta_deg)``). It need not lie on the grid.
    beamwidth_deg : float
        Full -3 dB beamwidth in degrees (default 20).

    Returns
    -------
    ndarray, float, shape (M,)
        1 at the look direction, exactly ``1/sqrt(2)`` at ``beamwidth_deg / 2`` off
        axis, falling smoothly towards 0 (a Gaussian in the great-circle angle; see the
        module docstring).

    Examples
    --------
    >>> from sim.geometry import Directions
    >>> look = Directions.from_degrees(90, 90)
    >>> grid = Directions.from_degrees([90, 100, 180], [90, 90, 90])
    >>> desired_response(grid, look).round(4)
    array([1.    , 0.7071, 0.    ])
    """
    if not isinstance(directions, Directions):
        raise TypeError("directions must be a sim.geometry.Directions")
    if not isinstance(look, Directions) or look.n != 1:
        raise ValueError("look must be a Directions of length 1, e.g. "
                         "Directions.from_degrees(phi_deg, theta_deg)")
    angle = great_circle_angle(directions, look)[:, 0]
    return gaussian_lobe(angle, beamwidth_deg)
