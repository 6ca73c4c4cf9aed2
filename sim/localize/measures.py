"""LOCATA's measures of localisation and tracking, on directions in the head frame.

After Evers et al., "LOCATA Challenge -- Evaluation Tasks and Measures" (IWAENC 2018)
and "The LOCATA Challenge: Acoustic Source Localization and Tracking" (IEEE/ACM TASLP
28, 2020):

* per frame, the estimates are assigned one-to-one to the *active* sources (Hungarian
  assignment on the great-circle angle, :func:`scipy.optimize.linear_sum_assignment`);
  an assigned pair farther apart than the gate is no match;
* a matched source contributes its azimuth error (wrapped to [0, 180] deg), its
  polar-angle (theta, elevation) error and the great-circle error; their means over
  frames are the mean absolute errors;
* an active source without a match is a *missed detection*, an estimate without a
  match a *false detection*; the rates are per active source-frame and per estimate;
* tracking: the OSPA distance (Schuhmacher, Vo & Vo, "A consistent metric for
  performance evaluation of multi-object filters", IEEE TSP 56, 2008) between the set
  of tracks and the set of active sources at every frame, with the great-circle angle
  as base distance, cut-off ``c`` and order ``p``:
  ``OSPA = ( (min_pi sum_i min(c, d(x_i, y_pi(i)))^p + c^p |n - m|) / max(m, n) )^(1/p)``
  (0 when both sets are empty, ``c`` when one is).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from sim.geometry import Directions

__all__ = ["Match", "match_directions", "azimuth_error_deg", "ospa_deg"]


@dataclass(frozen=True)
class Match:
    """The one-to-one assignment of one frame.

    Attributes
    ----------
    pairs : list of (int, int)
        (source index, estimate index) of the matches within the gate.
    error_deg : ndarray (len(pairs),)
        Great-circle error of each match, deg.
    missed : list of int
        Sources without a match.
    false : list of int
        Estimates without a match.
    """

    pairs: list
    error_deg: np.ndarray
    missed: list
    false: list


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    if a.shape[0] == 0 or b.shape[0] == 0:
        return np.zeros((a.shape[0], b.shape[0]))
    return np.rad2deg(Directions.from_vectors(a).angle_to(Directions.from_vectors(b)))


def match_directions(true_vectors, est_vectors, gate_deg: float) -> Match:
    """Assign estimates (E, 3) to sources (S, 3) within ``gate_deg``."""
    t = np.asarray(true_vectors, dtype=float).reshape(-1, 3)
    e = np.asarray(est_vectors, dtype=float).reshape(-1, 3)
    ang = _angles(t, e)
    pairs = []
    if ang.size:
        rows, cols = linear_sum_assignment(ang)
        pairs = [(int(r), int(c)) for r, c in zip(rows, cols) if ang[r, c] <= gate_deg]
    src = {r for r, _ in pairs}
    est = {c for _, c in pairs}
    return Match(pairs, np.array([ang[r, c] for r, c in pairs]),
                 [i for i in range(t.shape[0]) if i not in src],
                 [j for j in range(e.shape[0]) if j not in est])


def azimuth_error_deg(true_deg, est_deg) -> np.ndarray:
    """Absolute azimuth difference wrapped to [0, 180] deg."""
    d = np.mod(np.asarray(est_deg, float) - np.asarray(true_deg, float) + 180.0, 360.0)
    return np.abs(d - 180.0)


def ospa_deg(true_vectors, est_vectors, cutoff_deg: float = 30.0, order: float = 1.0
             ) -> float:
    """OSPA distance between two sets of directions (S, 3) and (E, 3), deg."""
    t = np.asarray(true_vectors, dtype=float).reshape(-1, 3)
    e = np.asarray(est_vectors, dtype=float).reshape(-1, 3)
    m, n = t.shape[0], e.shape[0]
    if m == 0 and n == 0:
        return 0.0
    if m == 0 or n == 0:
        return float(cutoff_deg)
    d = np.minimum(_angles(t, e), cutoff_deg) ** order
    rows, cols = linear_sum_assignment(d)
    total = d[rows, cols].sum() + cutoff_deg ** order * abs(m - n)
    return float((total / max(m, n)) ** (1.0 / order))
