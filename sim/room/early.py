"""The early part of a head-related RIR: the direct path and the image sources.

pra's image source model is run for one receiver at the head centre
(``Room.image_source_model()``, :func:`image_sources`); for each visible image k we take
its position, order and per-octave-band wall attenuation ``damping`` (amplitude,
product of ``sqrt(1 - alpha)`` over the walls hit). The arrival's short filter is built
on a coarse FFT grid of ``n_fft_short`` points (256 at 16 kHz, i.e. 16 ms; scaled with
fs) by :func:`early_rir`::

    H_k(f) = head.transfer(f, u_k, r_k) * G_k(f) * A_air,k(f) / (4 pi r_k)
             * exp(-j 2 pi f (frac_k + P) / fs) * W(f)

* ``u_k`` the direction of arrival brought into the head frame by ``R.T``; ``r_k`` the
  image distance from the head centre. The head is evaluated at the arrival's own
  distance (``distance=r_k``), so an analytic sphere gets the near field of the 1 m
  direct path right; a measured head (SOFA) ignores the distance and uses its
  measurement distance (per the HeadModel protocol), which is exact only for arrivals
  at that distance (level and near-field differences elsewhere: the 1/(4 pi r)
  spreading is still applied exactly).
* ``G_k(f)`` the wall attenuation: the band amplitudes interpolated smoothly with pra's
  own power-complementary Antoni octave filters, ``G(f) = sum_b d_b g_b(f)^2``
  (``sum_b g_b^2 = 1``), the frequency response that pra's ``octave_bands.synthesis``
  produces. **Zero phase** (a real, positive gain).
* the exact delay ``r_k / c`` is split into an integer part and a fraction; the
  fraction (plus a pre-delay ``P = n_fft_short // 4`` samples that holds the
  non-causal part of the head response, which leads the centre by up to radius / c,
  and of the interpolation filters) is a linear phase. The short IR ``irfft(H_k)`` is
  overlap-added at sample ``floor(r_k fs / c) - P``.
* ``W(f)`` a raised-cosine roll-off from 0.9 * fs/2 to fs/2 (zero at Nyquist), so that
  the band-limited fractional delay has a compact impulse response and the coarse grid
  is exact: below 0.9 * fs/2 the RIR's spectrum equals the head transfer times
  ``exp(-j w r / c) / (4 pi r)`` (< -60 dB error in the tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pyroomacoustics.acoustics import antoni_magnitude_octave_filter_response
from scipy.signal import butter, sosfiltfilt

__all__ = ["Arrivals", "image_sources", "band_filters", "band_gain", "early_rir",
           "ism_highpass", "ISM_HIGHPASS_HZ"]


@dataclass(frozen=True)
class Arrivals:
    """The acoustic arrivals of one source (image sources, room frame)."""

    positions: np.ndarray   # (K, 3) room frame, m (image sources)
    damping: np.ndarray     # (K, B) amplitude per band (B = 1: flat)
    orders: np.ndarray      # (K,)
    #: (K, 3) un-mirrored emission directions and the RadiatingSource whose pattern
    #: D_k(f) multiplies each arrival (None: no frequency-dependent pattern)
    emission: np.ndarray | None = None
    radiation: object = None

    @classmethod
    def direct(cls, source) -> "Arrivals":
        """The direct path only (anechoic)."""
        return cls(np.asarray(source, float)[None, :], np.ones((1, 1)),
                   np.zeros(1, dtype=int))


def image_sources(pra_room, source) -> Arrivals:
    """The visible image sources of ``source`` in a pra room with one microphone at the
    head centre, after ``image_source_model()`` (the direct path exact in float64)."""
    src = pra_room.sources[0]
    vis = np.asarray(pra_room.visibility[0][0], dtype=bool)
    if src.images is None or not np.any(vis):
        return Arrivals(np.zeros((0, 3)), np.zeros((0, 1)), np.zeros(0, dtype=int))
    imgs = np.asarray(src.images, dtype=float).T[vis]
    orders = np.asarray(src.orders)[vis]
    damp = np.asarray(src.damping, dtype=float).T[vis]
    imgs[orders == 0] = source       # exact float64 direct path
    return Arrivals(imgs, damp, orders)


def band_filters(filter_bank, fs, n_fft) -> np.ndarray:
    """pra's Antoni octave filter magnitudes (B, n_fft // 2 + 1) of ``filter_bank``."""
    G = antoni_magnitude_octave_filter_response(
        n_fft, filter_bank.centers, filter_bank.bands, fs, filter_bank.overlap_ratio,
        filter_bank.slope)[0]
    return np.asarray(G, dtype=float)


def band_gain(filter_bank, fs, n_fft, damping) -> np.ndarray:
    """Zero-phase gains (K, F) on an n_fft grid from per-band amplitudes (K, B)."""
    B = damping.shape[1]
    if B == 1:
        return np.repeat(damping, n_fft // 2 + 1, axis=1)
    g2 = band_filters(filter_bank, fs, n_fft) ** 2     # (B, F)
    return damping @ g2


def head_transfer(head, f, dirs, r) -> np.ndarray:
    """``head.transfer(f, dirs, r)`` (F, K, N) with a real DC bin (a head whose DC value
    is not finite gets the magnitude of its lowest non-zero frequency there)."""
    try:
        H = np.asarray(head.transfer(f, dirs, r))
        if not np.all(np.isfinite(H[0])):
            raise ValueError
    except ValueError:
        H1 = np.asarray(head.transfer(f[1:], dirs, r))
        H = np.concatenate([np.abs(H1[:1]), H1], axis=0)
    H = np.array(H, dtype=complex)
    H[0] = H[0].real
    return H


def early_rir(room, arr: Arrivals, chunk: int = 1024) -> np.ndarray:
    """The arrivals ``arr`` through the head of :class:`~sim.room.HeadRoom` ``room``:
    (N, T) at ``room.fs``, ``T = room.n_samples`` (see the module docstring)."""
    N, T, fs = room.head.n_mics, room.n_samples, room.fs
    ns, P = room.n_fft_short, room.pre_delay
    F = ns // 2 + 1
    f = np.arange(F) * fs / ns
    taper = np.ones(F)
    f1, f2 = 0.9 * fs / 2, fs / 2
    band = f > f1
    taper[band] = 0.5 * (1 + np.cos(np.pi * (f[band] - f1) / (f2 - f1)))
    out = np.zeros((N, T + ns))
    v = arr.positions - room.head_position
    r = np.linalg.norm(v, axis=1)
    start = np.floor(r / room.c * fs).astype(np.int64) - P
    keep = start < T
    if not np.any(keep):
        return out[:, :T]
    v, r, start, damp = v[keep], r[keep], start[keep], arr.damping[keep]
    emit = None if arr.radiation is None else arr.emission[keep]
    frac = r / room.c * fs - np.floor(r / room.c * fs)
    if room.air_absorption:
        air = room.air_coefficients()
        damp = np.broadcast_to(damp, (len(r), len(air))) * np.exp(-0.5 * air[None] * r[:, None])
    gains = band_gain(room.filter_bank, fs, ns, damp) / (4 * np.pi * r[:, None])  # (K, F)
    for k0 in range(0, len(r), chunk):
        sl = slice(k0, k0 + chunk)
        dirs = room.head_frame_directions(v[sl])
        H = head_transfer(room.head, f, dirs, r[sl])                    # (F, K, N)
        ph = np.exp(-2j * np.pi * np.outer(frac[sl] + P, np.arange(F)) / ns)  # (K, F)
        spec = H * (gains[sl] * ph * taper).T[:, :, None]
        if emit is not None:                    # the source's pattern D_k(f), (F, K)
            spec *= arr.radiation.response(f, emit[sl])[:, :, None]
        h = np.fft.irfft(spec, n=ns, axis=0)                            # (ns, K, N)
        idx = start[sl, None] + np.arange(ns)[None, :]                  # (K, ns)
        ok = idx >= 0
        idx = np.where(ok, idx, 0)
        for n in range(N):
            w = np.where(ok, h[:, :, n].T, 0.0)
            out[n] += np.bincount(idx.ravel(), weights=w.ravel(), minlength=T + ns)[:T + ns]
    return out[:, :T]


#: pyroomacoustics' RIR high-pass (its ``rir_hpf_*`` constants): 2nd-order Butterworth
#: at 10 Hz, applied forwards and backwards; with the "ism" engine and ``ism_highpass=True``.
ISM_HIGHPASS_HZ = 10.0


def ism_highpass(rir: np.ndarray, fs: float) -> np.ndarray:
    """(N, T) RIRs high-passed as pyroomacoustics does (:data:`ISM_HIGHPASS_HZ`)."""
    sos = butter(2, ISM_HIGHPASS_HZ, btype="highpass", fs=fs, output="sos")
    return np.ascontiguousarray(sosfiltfilt(sos, rir, axis=1))
