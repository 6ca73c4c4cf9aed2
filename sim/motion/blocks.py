"""Time-varying convolution: static renders of successive poses, crossfaded.

Pose k holds at sample ``t_k = k * hop``. Its static output ``y_k = x * h_k`` is needed
only on ``(t_{k-1}, t_{k+1})``; there it is weighted by the raised-cosine window

    w_k(t) = cos^2(pi (t - t_k) / (2 hop)),   |t - t_k| < hop,

and the weighted outputs are added. Between ``t_k`` and ``t_{k+1}`` exactly two windows
overlap and ``w_k + w_{k+1} = cos^2 + sin^2 = 1``, so

    y(t) = sum_k w_k(t) (x * h_k)(t) = sum_tau [sum_k w_k(t) h_k(tau)] x(t - tau):

the output of a time-varying system whose impulse response at time t is the poses'
responses interpolated with smooth (C1) weights. A constant trajectory gives exactly
the static convolution (rounding only); the output's rate of change is bounded by the
poses' differences, so there is no click at a block edge (there are no hard edges).

Each pose's segment is computed by FFT convolution of its input segment (length
``2 hop + L - 1``) with ``h_k``: cost per pose one forward FFT of the input, N of the
response (skipped while the response does not change) and N inverse FFTs.

``window="rectangular"`` switches hard at ``t_k +- hop / 2`` instead (block switching
without crossfade, for comparison).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import fft as sfft
from scipy.signal import oaconvolve

__all__ = ["crossfade_convolve", "crossfade_windows", "WINDOWS"]

#: Crossfade windows.
WINDOWS = ("raised_cosine", "rectangular")


def crossfade_windows(t: np.ndarray, t_k: int, hop: int, window: str = "raised_cosine"):
    """Weight of the pose at ``t_k`` at samples ``t`` (any integers)."""
    u = (np.asarray(t, dtype=float) - t_k) / hop
    if window == "rectangular":
        return ((u >= -0.5) & (u < 0.5)).astype(float)
    w = np.cos(0.5 * np.pi * u) ** 2
    w[np.abs(u) >= 1.0] = 0.0
    return w


def crossfade_convolve(x: np.ndarray, rirs: Sequence, hop: int, n_out: int,
                       window: str = "raised_cosine") -> np.ndarray:
    """``sum_k w_k(t) (x * rirs[k])(t)`` for t in [0, n_out) (see the module docstring).

    Parameters
    ----------
    x : ndarray (T_x,)
        Dry input.
    rirs : sequence of ndarray (N, L)
        Impulse response of each pose (indexable, may be lazy); the same object at
        consecutive poses is transformed once. All of one shape.
    hop : int
        Samples between poses. With one pose this is a plain convolution.
    n_out : int
        Output length.
    window : {"raised_cosine", "rectangular"}

    Returns
    -------
    ndarray (N, n_out)
    """
    if window not in WINDOWS:
        raise ValueError(f"window must be one of {list(WINDOWS)}, got {window!r}")
    x = np.asarray(x, dtype=float)
    K = len(rirs)
    if K == 0:
        raise ValueError("crossfade_convolve needs at least one pose")
    h0 = np.asarray(rirs[0], dtype=float)
    N, L = h0.shape
    if K == 1:          # a still pose; one render of this signal: no spectra to share
        y = oaconvolve(h0, x[None, :], axes=1)[:, :n_out]
        return np.pad(y, ((0, 0), (0, n_out - y.shape[1])))
    hop = int(hop)
    out = np.zeros((N, n_out))
    nfft = sfft.next_fast_len(2 * hop + L - 1, real=True)
    xp = np.concatenate([np.zeros(L - 1), x, np.zeros(max(0, n_out + hop - x.size))])
    prev, H = None, None
    for k in range(K):
        tk = k * hop
        a, b = max(0, tk - hop), min(n_out, tk + hop)
        if a >= b:
            continue
        h = rirs[k]
        if h is not prev:
            hk = np.asarray(h, dtype=float)
            if hk.shape != (N, L):
                raise ValueError(f"pose {k}: response has shape {hk.shape}, pose 0 {(N, L)}")
            H, prev = sfft.rfft(hk, nfft, axis=1), h
        seg = xp[a:b + L - 1]                     # x[a - L + 1 : b], zero outside
        X = sfft.rfft(seg, nfft)
        y = sfft.irfft(H * X[None, :], nfft, axis=1)[:, L - 1:L - 1 + (b - a)]
        out[:, a:b] += y * crossfade_windows(np.arange(a, b), tk, hop, window)[None, :]
    return out
