"""Several talkers from one-talker frames: votes of short frames, their modes on the sphere.

Speech is sparse in time: in most short frames (tens of ms) of a mixture one talker
dominates, so each frame's single strongest direction is a vote for one of the talkers
(the W-disjoint orthogonality of speech; the single-source-frame histograms of Pavlidi,
Griffin, Puigt & Mouchtaris, "Real-time multiple sound source localization and counting
using a circular microphone array", IEEE TASLP 21, 2013). The votes ``u_k`` (unit
vectors, weights ``w_k``: the frame's spectrum peak) are smoothed on the sphere with a
von Mises-Fisher kernel,

``h(d) = sum_k w_k exp(kappa (u_k . d - 1))``,  ``kappa = 1 / sigma^2``,

whose ``n_sources`` largest local maxima on the grid are the talkers; each is then moved
to the exact mode of ``h`` by mean shift on the sphere (``d <- normalise(sum_k w_k
K(u_k . d) u_k)``, a fixed-point iteration that climbs ``h``). Two talkers closer than
about twice ``sigma`` merge into one mode.
"""

from __future__ import annotations

import numpy as np

from sim.geometry import Directions
from sim.localize.peaks import peak_grid

__all__ = ["DEFAULT_KERNEL_DEG", "vote_density", "vote_modes"]

#: Width sigma of the smoothing kernel, deg.
DEFAULT_KERNEL_DEG = 2.0
_MEAN_SHIFT_STEPS = 50
_MEAN_SHIFT_TOL = 1e-10


def vote_density(votes: np.ndarray, weights: np.ndarray, directions: Directions,
                 kernel_deg: float = DEFAULT_KERNEL_DEG) -> np.ndarray:
    """``h(d)`` of (K, 3) votes with weights (K,) at every direction, shape (M,)."""
    kappa = 1.0 / np.deg2rad(kernel_deg) ** 2
    return np.exp(kappa * (directions.vectors @ votes.T - 1.0)) @ weights


def _mean_shift(u: np.ndarray, votes: np.ndarray, weights: np.ndarray, kappa: float
                ) -> np.ndarray:
    for _ in range(_MEAN_SHIFT_STEPS):
        c = votes @ u
        # scaled by the nearest vote's kernel: the step's direction is unchanged, and a
        # start far from every vote (exp underflows to 0) still moves towards the nearest
        k = weights * np.exp(kappa * (c - c.max()))
        nxt = k @ votes
        norm = np.linalg.norm(nxt)
        if not norm > 0:
            return u
        nxt /= norm
        if 1.0 - nxt @ u < _MEAN_SHIFT_TOL:
            return nxt
        u = nxt
    return u


def vote_modes(votes, weights, grid: Directions, n_sources: int,
               kernel_deg: float = DEFAULT_KERNEL_DEG) -> tuple[Directions, np.ndarray]:
    """The ``n_sources`` strongest modes of the votes and their densities (largest
    first)."""
    v = np.asarray(votes, dtype=float).reshape(-1, 3)
    w = np.asarray(weights, dtype=float)
    if v.shape[0] != w.size or v.shape[0] == 0:
        raise ValueError(f"need one weight per vote and at least one vote, got "
                         f"{v.shape[0]} votes and {w.size} weights")
    h = vote_density(v, w, grid, kernel_deg)
    kappa = 1.0 / np.deg2rad(kernel_deg) ** 2
    modes = np.array([_mean_shift(grid.vectors[i], v, w, kappa)
                      for i in peak_grid(grid).find_peaks(h, n_sources)])
    d = Directions.from_vectors(modes)
    dens = vote_density(v, w, d, kernel_deg)
    order = np.argsort(-dens, kind="stable")
    return d[order], dens[order]
