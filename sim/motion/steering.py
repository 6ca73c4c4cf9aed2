"""Steering that follows a moving head: which look direction each pose uses.

The study assumes a known direction of arrival. When the head moves, the target's
direction in the head frame changes; a beamformer can follow it:

* ``"fixed"`` -- no compensation: the design for the target's direction at t = 0 for
  the whole signal (what a static design does on a moving head);
* ``"bank"`` -- a bank of fixed designs on a grid of look directions (``step_deg``,
  default 5 deg): each pose uses the grid look nearest to the target's head-frame
  direction, and the outputs of successive designs are crossfaded with the same
  raised-cosine windows as the poses (:mod:`sim.motion.blocks`), so switching designs
  makes no click.
* ``"polynomial"`` -- one polynomial beamformer (``rlsfip_1d``, ``rlsfip_2d``:
  :class:`beamforming.polynomial.PolynomialDesign`) steered per sample:
  ``y(t) = sum_k D_az(t)^p_k D_el(t)^q_k y_k(t)`` with the branch outputs
  ``y_k = sum_n fir_{k,n} * x_n`` (:class:`PolynomialSteered`). D(t) is the target's
  head-frame look mapped to the design's steering coordinates at every pose and
  interpolated linearly between poses, per sample (:func:`polynomial_coords`). A look
  outside the design's steering range is *clipped* to its edge (azimuth, theta
  separately): the beamformer then looks at the nearest look it covers.

A design whose grid is the horizontal ring (``rlsfi_1d``, ``plane="ring"``) can only
look along that plane: its bank looks are the target's head-frame azimuth at theta =
90 deg (its ring's theta); a sphere design (``plane="sphere"``) looks at (azimuth, theta).

:class:`SteeredBeamformer` applies the steered, time-varying filter-and-sum to
microphone signals (N, T): for every design d in use, ``out_d = sum_n fir_{d,n} * x_n``
(one FFT of the input shared by all designs), then ``y(t) = sum_d W_d(t) out_d(t)``
with ``W_d`` the sum of the windows of the poses that use d (``sum_d W_d = 1``).
"""

from __future__ import annotations

import numpy as np
from scipy import fft as sfft

from sim.geometry import Directions
from sim.motion.blocks import crossfade_windows

__all__ = ["STEERING", "steering_looks", "SteeredBeamformer", "look_key",
           "polynomial_coords", "PolynomialSteered"]

#: The steerings of a moving head's beamformer (``motion.steering``): one look for the
#: whole schedule, the nearest look of a bank at each pose, a polynomial design steered
#: per sample.
STEERING = ("fixed", "bank", "polynomial")
_PLANES = ("ring", "sphere")


def look_key(azimuth_deg: float, theta_deg: float) -> tuple[float, float]:
    """A hashable look direction (deg, rounded to 1e-6, azimuth in [0, 360))."""
    return (round(float(azimuth_deg) % 360.0, 6) % 360.0, round(float(theta_deg), 6))


def steering_looks(directions: Directions, steering: str, plane: str = "sphere",
                   step_deg: float = 5.0, ring_theta_deg: float = 90.0) -> tuple[list, np.ndarray]:
    """The looks a steering uses along a pose schedule.

    Parameters
    ----------
    directions : Directions (K,)
        The target's direction in the head frame at every pose.
    steering : {"fixed", "bank"}
        (``"polynomial"`` is refused: see :func:`polynomial_coords`.)
    plane : {"sphere", "ring"}
        Where the design can look: anywhere, or on its ring only (theta =
        ``ring_theta_deg``, 90: the horizontal plane of the head).
    step_deg : float
        Grid step of the bank (azimuth and theta), deg.

    Returns
    -------
    looks : list of (azimuth_deg, theta_deg)
        The distinct looks, in order of first use.
    index : ndarray (K,) int
        The look of every pose.
    """
    if steering not in STEERING:
        raise ValueError(f"steering must be one of {list(STEERING)}, got {steering!r}")
    if steering == "polynomial":
        raise ValueError("steering 'polynomial' has no grid of looks: steer a polynomial "
                         "design with polynomial_coords and PolynomialSteered")
    if plane not in _PLANES:
        raise ValueError(f"plane must be one of {list(_PLANES)}, got {plane!r}")
    if not (np.isfinite(step_deg) and 0 < step_deg <= 90):
        raise ValueError(f"step_deg must lie in (0, 90] deg, got {step_deg!r}")
    az = directions.azimuth_deg
    th = directions.theta_deg if plane == "sphere" else np.full(az.shape, float(ring_theta_deg))
    if steering == "fixed":
        az, th = np.full(az.shape, az[0]), np.full(th.shape, th[0])
    else:
        if plane == "sphere":
            th = np.clip(np.round(th / step_deg) * step_deg, 0.0, 180.0)
        az = np.round(az / step_deg) * step_deg
        az[(th == 0.0) | (th == 180.0)] = 0.0          # the poles have one look each
    keys = [look_key(a, t) for a, t in zip(az, th)]
    looks: dict = {}
    index = np.array([looks.setdefault(k, len(looks)) for k in keys], dtype=int)
    return list(looks), index


def _rfft_filter_and_sum(x: np.ndarray, firs, n: int) -> list:
    """``sum_n fir_n * x_n`` (first ``n`` samples, zero-padded) for every FIR (N, L) of
    ``firs``, with one FFT of the signals ``x`` (N, T) shared by all."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    N, L = firs[0].shape
    if x.shape[0] != N:
        raise ValueError(f"signals have {x.shape[0]} channels, the beamformer {N}")
    nfft = sfft.next_fast_len(x.shape[1] + L - 1, real=True)
    X = sfft.rfft(x, nfft, axis=1)
    out = []
    for f in firs:
        y = sfft.irfft(np.einsum("nk,nk->k", X, sfft.rfft(f, nfft, axis=1)), nfft)[:n]
        out.append(np.pad(y, (0, n - y.size)))
    return out


def polynomial_coords(directions: Directions, times_s, steering, fs: float,
                      n_samples: int, plane: str = "sphere") -> np.ndarray:
    """Per-sample steering coordinates D(t) (n_samples, 2) of a polynomial design.

    Parameters
    ----------
    directions : Directions (K,)
        The target's direction in the head frame at every pose.
    times_s : ndarray (K,)
        The poses' times, s (increasing).
    steering : beamforming.polynomial.SteeringRange
        The design's steering range.
    fs : float
        Sampling rate, Hz.
    n_samples : int
        Output length.
    plane : {"sphere", "ring"}
        A ring design (1-D range) follows the azimuth only.

    Returns
    -------
    ndarray (n_samples, 2)
        ``(D_az, D_el)`` in [-1, 1]: each pose's look clipped to the steering range
        (azimuth and theta separately; azimuth unwrapped around the range's centre),
        mapped by ``steering.coords``, linearly interpolated between poses (constant
        before the first and after the last).
    """
    if plane not in _PLANES:
        raise ValueError(f"plane must be one of {list(_PLANES)}, got {plane!r}")
    t = np.asarray(times_s, dtype=float)
    if t.shape != (directions.n,):
        raise ValueError(f"times_s must have one time per direction ({directions.n}), "
                         f"got shape {t.shape}")
    lo, hi = steering.azimuth_deg
    mid = 0.5 * (lo + hi)
    # the azimuth nearest the range's centre modulo 360, then clipped to the range
    az = mid + np.mod(directions.azimuth_deg - mid + 180.0, 360.0) - 180.0
    az = np.clip(az, lo, hi)
    t0, t1 = steering.theta_deg
    th = (np.clip(directions.theta_deg, t0, t1) if plane == "sphere" and steering.two_d
          else np.full(az.shape, float(t0)))
    c = steering.coords(Directions.from_degrees(az, th))           # (K, 2)
    ts = np.arange(int(n_samples)) / float(fs)
    return np.stack([np.interp(ts, t, c[:, 0]), np.interp(ts, t, c[:, 1])], axis=1)


class PolynomialSteered:
    """A polynomial filter-and-sum beamformer steered per sample by D(t).

    Parameters
    ----------
    branches : ndarray (K, N, L)
        The FIR filters of the polynomial's branches
        (:meth:`beamforming.polynomial.PolynomialDesign.fir_branches`).
    exponents : ndarray (K, 2) int
        The branches' powers of (D_az, D_el) (``PolynomialDesign.exponents``).
    coords : ndarray (n_samples, 2) or (2,)
        D(t) per sample (:func:`polynomial_coords`) or one fixed look.
    n_samples : int
        Output length.
    """

    def __init__(self, branches, exponents, coords, n_samples: int):
        self.branches = np.asarray(branches, dtype=float)
        self.exponents = np.asarray(exponents, dtype=int)
        if self.branches.ndim != 3 or self.exponents.shape != (self.branches.shape[0], 2):
            raise ValueError(f"branches must be (K, N, L) and exponents (K, 2); got "
                             f"{self.branches.shape} and {self.exponents.shape}")
        self.n = int(n_samples)
        c = np.atleast_2d(np.asarray(coords, dtype=float))
        if c.shape[0] == 1:
            c = np.repeat(c, self.n, axis=0)
        if c.shape != (self.n, 2):
            raise ValueError(f"coords must be (n_samples, 2) = ({self.n}, 2) or (2,), "
                             f"got {np.shape(coords)}")
        if not np.all(np.abs(c) <= 1.0 + 1e-12):
            raise ValueError("coords must lie in [-1, 1] (the design's steering range)")
        # the polynomial's powers per sample (K, n): y = sum_k powers_k * y_k
        self.powers = (c[:, 0][None] ** self.exponents[:, 0:1]
                       * c[:, 1][None] ** self.exponents[:, 1:2])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The steered output (n_samples,) for microphone signals ``x`` (N, T)."""
        ys = _rfft_filter_and_sum(x, list(self.branches), self.n)
        return np.einsum("kt,kt->t", self.powers, np.asarray(ys))


class SteeredBeamformer:
    """A filter-and-sum beamformer that switches designs per pose, crossfaded.

    Parameters
    ----------
    firs : sequence of ndarray (N, L)
        The FIR filters of each design (one per look).
    index : ndarray (K,) int
        The design of every pose (into ``firs``).
    hop : int
        Samples between poses.
    n_samples : int
        Output length (and the length the windows cover).
    """

    def __init__(self, firs, index, hop: int, n_samples: int):
        self.firs = [np.asarray(f, dtype=float) for f in firs]
        shapes = {f.shape for f in self.firs}
        if len(shapes) != 1:
            raise ValueError(f"all designs need FIR filters of one shape, got {sorted(shapes)}")
        self.index = np.asarray(index, dtype=int)
        if self.index.size == 0 or self.index.min() < 0 or self.index.max() >= len(self.firs):
            raise ValueError("index must name a design for every pose")
        self.hop, self.n = int(hop), int(n_samples)
        used = np.unique(self.index)
        self.weights = {int(d): np.zeros(self.n) for d in used}
        if self.index.size == 1:
            self.weights[int(self.index[0])][:] = 1.0
        else:
            for k, d in enumerate(self.index):
                tk = k * self.hop
                a, b = max(0, tk - self.hop), min(self.n, tk + self.hop)
                if a < b:
                    self.weights[int(d)][a:b] += crossfade_windows(np.arange(a, b), tk, self.hop)

    def outputs(self, x: np.ndarray) -> dict:
        """``{design: sum_n fir_n * x_n}`` (first ``n_samples`` samples) for each design
        in use, for microphone signals ``x`` (N, T)."""
        used = list(self.weights)
        return dict(zip(used, _rfft_filter_and_sum(x, [self.firs[d] for d in used], self.n)))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The steered output (n_samples,) for microphone signals ``x`` (N, T)."""
        y = np.zeros(self.n)
        for d, o in self.outputs(x).items():
            y += self.weights[d] * o
        return y
