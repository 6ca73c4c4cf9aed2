"""Transfer functions between measured directions: nearest and spherical harmonics.

:class:`MeasuredGrid` holds impulse responses on M measured directions (after the
reading and normalisation of :class:`sim.head.sofa.SofaHead`) and evaluates the transfer
anywhere on the sphere:

* **nearest**: the measured direction nearest by great-circle angle (a k-d tree over
  the unit vectors; exact at measured directions);
* **spherical harmonics**: a Tikhonov-regularised least-squares fit of complex
  spherical harmonics of order ``sh_order`` per frequency, made after removing each
  impulse response's own arrival time (its low-frequency group delay,
  :func:`group_delay_and_level`); the arrival times are fitted with the same operator
  and re-applied at the requested directions. This separation lowers the order the
  data need (and absorbs measurement timing inconsistencies such as the MIT KEMAR set's
  ring-to-ring offsets of a few samples). The regularisation is relative to the largest
  eigenvalue of the normal matrix, weighted by ``1 + n (n + 1)`` for degree n.

Coverage: the grid spacing is the 95th percentile of the nearest-neighbour angles;
directions farther than :data:`COVERAGE_FACTOR` spacings from every measured one are
not covered (:attr:`MeasuredGrid.coverage_limit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import special
from scipy.spatial import cKDTree

from sim.geometry import Directions

__all__ = ["MeasuredGrid", "COVERAGE_FACTOR", "default_sh_order", "sh_basis",
           "group_delay_and_level"]

_GD_BAND_HZ = (300.0, 1500.0)     # band of the low-frequency group delay estimate
_GAIN_BAND_HZ = (300.0, 1000.0)   # band of the level normalisation
#: Coverage radius in units of the grid spacing.
COVERAGE_FACTOR = 1.5
_MAX_DEFAULT_SH_ORDER = 15


def default_sh_order(n_directions: int) -> int:
    """``floor(sqrt(M)) - 1`` capped at 15: the order M measured directions carry."""
    return max(0, min(_MAX_DEFAULT_SH_ORDER, int(math.isqrt(n_directions)) - 1))


def sh_basis(order: int, directions: Directions) -> np.ndarray:
    """Complex spherical harmonics up to ``order``, shape (M, (order + 1)**2)."""
    n_list, m_list = [], []
    for n in range(order + 1):
        for m in range(-n, n + 1):
            n_list.append(n)
            m_list.append(m)
    n_arr = np.array(n_list)[None, :]
    m_arr = np.array(m_list)[None, :]
    th = directions.theta[:, None]
    ph = directions.phi[:, None]
    if hasattr(special, "sph_harm_y"):
        return special.sph_harm_y(n_arr, m_arr, th, ph)
    return special.sph_harm(m_arr, n_arr, ph, th)  # scipy < 1.15 argument order


def group_delay_and_level(ir: np.ndarray, fs: float):
    """Per-IR low-frequency group delay and the band RMS magnitude of all IRs.

    Parameters
    ----------
    ir : ndarray, shape (..., L)
        Impulse responses.
    fs : float
        Their sampling rate, Hz.

    Returns
    -------
    gd : ndarray, shape (...)
        Group delay (phase slope between 300 and 1500 Hz), samples.
    level : float
        RMS magnitude over all responses between 300 and 1000 Hz.
    """
    L = ir.shape[-1]
    nfft = max(4096, 1 << int(math.ceil(math.log2(4 * L))))
    spec = np.fft.rfft(ir, nfft, axis=-1)
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    lo, hi = min(_GD_BAND_HZ[0], 0.05 * fs), min(_GD_BAND_HZ[1], 0.25 * fs)
    band = (f >= lo) & (f <= hi)
    # Unwrap from DC upwards so that the band's phase is continuous.
    upto = np.nonzero(band)[0][-1] + 1
    phase = np.unwrap(np.angle(spec[..., :upto]), axis=-1)[..., band[:upto]]
    fb = f[band]
    fc = fb - fb.mean()
    slope = (phase - phase.mean(axis=-1, keepdims=True)) @ fc / np.sum(fc ** 2)
    gd = -slope / (2 * np.pi) * fs
    glo, ghi = min(_GAIN_BAND_HZ[0], 0.05 * fs), min(_GAIN_BAND_HZ[1], 0.2 * fs)
    gband = (f >= glo) & (f <= ghi)
    level = float(np.sqrt(np.mean(np.abs(spec[..., gband]) ** 2)))
    return gd, level


@dataclass(eq=False)
class MeasuredGrid:
    """Impulse responses on measured directions and their interpolation.

    Parameters
    ----------
    directions : Directions
        The M measured directions.
    hrirs : ndarray, shape (M, N, L)
        Impulse responses at ``fs``; the reference arrival is at ``delay`` seconds.
    fs : float
        Sampling rate, Hz.
    delay : float
        Seconds from sample 0 of ``hrirs`` to the reference time.
    sh_order : int
        Order of the spherical-harmonic fit.
    sh_regularization : float
        Tikhonov parameter (see the module docstring).
    """

    directions: Directions
    hrirs: np.ndarray
    fs: float
    delay: float
    sh_order: int
    sh_regularization: float
    grid_spacing: float = field(init=False)
    _tree: cKDTree = field(init=False, repr=False)
    _sh_matrix: np.ndarray | None = field(default=None, init=False, repr=False)
    _tau: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self):
        self._tree = cKDTree(self.directions.vectors)
        if self.directions.n > 1:
            dd, _ = self._tree.query(self.directions.vectors, k=2)
            nn = 2 * np.arcsin(np.clip(dd[:, 1] / 2, 0, 1))
            self.grid_spacing = float(np.percentile(nn, 95))
        else:
            self.grid_spacing = 0.0

    @property
    def coverage_limit(self) -> float:
        """Radius around the measured directions regarded as covered, rad."""
        return COVERAGE_FACTOR * self.grid_spacing

    def nearest(self, directions: Directions):
        """Index (M,) of the nearest measured direction and the angle to it (M,), rad."""
        if not isinstance(directions, Directions):
            raise ValueError("directions must be a sim.geometry.Directions")
        dd, idx = self._tree.query(directions.vectors, k=1)
        ang = 2 * np.arcsin(np.clip(dd / 2, 0, 1))
        return np.atleast_1d(idx), np.atleast_1d(ang)

    def measured(self, f: np.ndarray, index=None) -> np.ndarray:
        """Transfer at the measured directions ``index`` (all: None), (F, M_sel, N)."""
        h = self.hrirs if index is None else self.hrirs[index]
        m, n, L = h.shape
        t = np.arange(L) / self.fs - self.delay
        e = np.exp(-2j * np.pi * f[:, None] * t[None, :])          # (F, L)
        return (e @ h.reshape(m * n, L).T).reshape(f.size, m, n)

    def nearest_transfer(self, f: np.ndarray, index: np.ndarray) -> np.ndarray:
        """Transfer (F, M, N) at the measured directions ``index`` (M,), repeats
        evaluated once."""
        uniq, inv = np.unique(index, return_inverse=True)
        return self.measured(f, uniq)[:, inv.ravel(), :]

    def sh_operator(self) -> np.ndarray:
        """The regularised least-squares fit, (Q, M) (memoised)."""
        if self._sh_matrix is None:
            y = sh_basis(self.sh_order, self.directions)              # (Mm, Q)
            gram = y.conj().T @ y
            deg = np.concatenate([[n] * (2 * n + 1) for n in range(self.sh_order + 1)])
            lam = self.sh_regularization * np.linalg.eigvalsh(gram).max()
            reg = lam * np.diag(1.0 + deg * (deg + 1.0))
            self._sh_matrix = np.linalg.solve(gram + reg, y.conj().T)   # (Q, Mm)
        return self._sh_matrix

    def arrival_times(self) -> np.ndarray:
        """Per-IR arrival time (M, N), s, relative to the reference: the low-frequency
        group delay (memoised)."""
        if self._tau is None:
            gd, _ = group_delay_and_level(self.hrirs, self.fs)
            self._tau = gd / self.fs - self.delay
        return self._tau

    def sh_transfer(self, f: np.ndarray, directions: Directions) -> np.ndarray:
        """Transfer (F, M, N) at ``directions`` from the spherical-harmonic fit with the
        arrival times removed and re-applied (see the module docstring)."""
        op = self.sh_operator()
        tau_meas = self.arrival_times()                                 # (Mm, N) s
        y_req = sh_basis(self.sh_order, directions)                     # (M, Q)
        tau_req = (y_req @ (op @ tau_meas)).real                        # (M, N)
        w = 2j * np.pi * f[:, None, None]
        x = self.measured(f) * np.exp(w * tau_meas[None])               # (F, Mm, N)
        coef = np.matmul(op[None], x)                                   # (F, Q, N)
        return np.matmul(y_req[None], coef) * np.exp(-w * tau_req[None])
