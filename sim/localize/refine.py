"""Coarse-to-fine refinement of a spectral peak below the grid spacing.

Around a grid peak ``u`` the spectrum is evaluated again on a small square lattice in
the tangent plane, ``normalise(u + tan(i h) e1 + tan(j h) e2)`` for ``|i|, |j| <= m``
with ``h = step / m`` (a ring grid: azimuth offsets only), moved to the best point, and
the step divided by ``m``; after ``levels`` levels the resolution is
``spacing / m^levels`` (5 deg / 27 = 0.19 deg with the defaults). Each level needs the
steering vectors of ``(2m + 1)^2`` new directions, a small fraction of the grid's.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sim.geometry import Directions

__all__ = ["tangent_basis", "local_lattice", "refine_peak"]

#: Lattice half-width m (points per side 2m + 1) and number of levels.
DEFAULT_HALF_WIDTH = 3
DEFAULT_LEVELS = 3


def tangent_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors orthogonal to unit vector ``u`` and to each other."""
    helper = np.array([0.0, 0.0, 1.0]) if abs(u[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(helper, u)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def local_lattice(u: np.ndarray, step_rad: float, half_width: int, ring: bool) -> np.ndarray:
    """Unit vectors (P, 3) of the lattice around ``u`` (``u`` itself first)."""
    offs = np.arange(-half_width, half_width + 1) * step_rad / half_width
    if ring:
        e1 = np.array([-u[1], u[0], 0.0])
        e1 /= max(np.linalg.norm(e1), 1e-300)
        a = offs[offs != 0]
        pts = np.cos(a)[:, None] * u + np.sin(a)[:, None] * e1
        return np.vstack([u, pts])
    e1, e2 = tangent_basis(u)
    ti, tj = np.meshgrid(np.tan(offs), np.tan(offs), indexing="ij")
    keep = ~((ti == 0) & (tj == 0))
    pts = u + ti[keep][:, None] * e1 + tj[keep][:, None] * e2
    return np.vstack([u, pts / np.linalg.norm(pts, axis=1, keepdims=True)])


def refine_peak(spectrum: Callable[[Directions], np.ndarray], start: Directions,
                spacing_rad: float, *, ring: bool = False, half_width: int = DEFAULT_HALF_WIDTH,
                levels: int = DEFAULT_LEVELS) -> tuple[Directions, float]:
    """The refined peak near ``start`` and the spectrum there.

    Parameters
    ----------
    spectrum : callable
        Spectrum of a set of directions, ``(P,)`` for P directions.
    start : Directions
        The grid peak (length 1).
    spacing_rad : float
        Grid spacing, rad: the first lattice spans +- one spacing.
    ring : bool
        Refine in azimuth only (keeps the ring's polar angle).
    """
    u = start.vectors[0]
    best = None
    step = float(spacing_rad)
    for _ in range(int(levels)):
        pts = Directions.from_vectors(local_lattice(u, step, half_width, ring))
        if ring:
            pts = Directions(pts.phi, np.full(pts.n, start.theta[0]))
        vals = np.asarray(spectrum(pts), dtype=float)
        i = int(np.argmax(vals))              # ties keep the centre (index 0)
        u, best = pts.vectors[i], float(vals[i])
        step /= half_width
    return Directions.from_vectors(u[None]), best
