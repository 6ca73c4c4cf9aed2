"""The late diffuse tail of a head-related RIR (the hybrid engine), from pra's ray tracer.

pra's ray tracer is run for ONE omni receiver at the head centre (pra's
``receiver_radius``, default 0.5 m; the histogram is normalised by the hit probability,
so the radius only affects the variance, not the energy). With the hybrid engine pra logs only
rays with more specular reflections than the ISM order (plus scattered energy), exactly
as its own hybrid ``compute_rir``; we use its energy histogram per octave band
``rt_histograms[0][0][0]`` (B, bins) as is, so the switch-over follows pra. The
histogram is in pra's units (ISM amplitude 1/r), hence divided by (4 pi)^2 for our
1/(4 pi r) convention; it is the energy per histogram bin of an omni receiver at the
head centre.

The tail is synthesised frame by frame (:func:`tail_rir`; STFT, frame ``n_fft_tail`` =
512 at 16 kHz, hop a quarter of it, Hann windows whose squares sum to one): in frame k,
bin f the microphone spectra are ``Y = sqrt(S_k(f)) L(f) Z`` with ``Z`` a vector of
independent unit complex Gaussians, ``S_k(f) = sum_b g_b(f)^2 E_b(t_k)`` the
histogram's per-band energy (linearly interpolated in time as pra does) spread over the
band with the same octave filters, and ``L(f) = C(f)^(1/2)`` (the unique Hermitian
square root, so the noise realisation does not depend on LAPACK's eigenvector phases;
:func:`hermitian_sqrt`) of the head's diffuse-field cross-spectral matrix
``C(f) = (1/4pi) sum_m w_m H(f, u_m) H(f, u_m)^H`` over ``n_tail_directions`` (1024)
Fibonacci directions (:func:`diffuse_cross_spectra`). This
is *identical in distribution* to summing M independent Gaussian noises, one per
direction, each filtered by the head (``sum_m H_m X_m`` with ``X_m ~ CN(0, s/M)`` is
``CN(0, s C)``), but costs N instead of M noise streams. So the tail has the coherence
of a diffuse field on this head, and an omni at the head centre (H = 1) gets exactly the
histogram energy (test). ``tail_method="directions"`` does the literal sum over
directions (slower; for checks). The head is evaluated at :func:`tail_distance` (the
distance sound travels before the tail starts, >= 5 m: nearly plane waves).

pra's own ``compute_rt_rir`` gives about 1.3x (+1.2 dB) more tail energy than its
histogram once its Poisson rate saturates (10^4 /s at 16 kHz: impulses that fall on the
same sample are counted once in its local power normalisation but added twice); decay
rates agree (T30 within 1-2 %).

The tail noise uses ``np.random.default_rng`` seeded by ``(seed, source position in
0.1 mm)``: the same seed and source give the same array bit for bit, and two sources in
one room get independent tails.
"""

from __future__ import annotations

import math

import numpy as np

from sim.geometry import Directions, fibonacci_grid
from sim.room.early import band_filters

__all__ = ["tail_distance", "tail_directions", "diffuse_cross_spectra", "hermitian_sqrt",
           "tail_mixing", "tail_rir"]


def tail_distance(max_order: int, room_dims) -> float:
    """Source distance at which the head is evaluated for the diffuse tail, m: the path
    of the first arrivals after the ISM (order ``max_order``), at least 5 m."""
    return max(5.0, (max_order + 1) * float(np.min(room_dims)))


def tail_directions(n: int) -> Directions:
    """Head-frame directions used for the diffuse tail (Fibonacci, weights 4pi/M)."""
    return fibonacci_grid(n)


def diffuse_cross_spectra(head, freqs_hz, directions: Directions, distance: float):
    """The head's diffuse-field cross-spectral matrix C (F, N, N), normalised so an
    omni at the centre has C = 1: ``C = (1/4pi) sum_m w_m H_m H_m^H``."""
    d = directions
    w = d.weights if d.weights is not None else np.full(d.n, 4 * np.pi / d.n)
    H = np.asarray(head.transfer(freqs_hz, d, distance))  # (F, M, N)
    return np.einsum("fmn,fmk,m->fnk", H, H.conj(), w / (4 * np.pi))


def hermitian_sqrt(C: np.ndarray) -> np.ndarray:
    """The unique Hermitian positive semi-definite square root ``L = U sqrt(lam) U^H``
    (``L L^H = L^2 = C``) of each Hermitian PSD matrix of ``C`` (F, N, N).

    Why not ``U sqrt(lam)``: every eigenvector of ``eigh`` is defined only up to a unit
    phase (and a degenerate eigenspace only up to a unitary), and LAPACK's choice
    depends on the BLAS kernel (OpenBLAS Haswell vs SandyBridge flip some columns). Any
    such ``L`` has ``L L^H = C``, but ``L Z`` is then a different noise realisation on
    each machine. ``U sqrt(lam) U^H`` is a function of ``C`` alone, so the phases cancel.

    Eigenvalues below ``N eps lam_max`` are set to zero: ``C`` is PSD by construction
    (a positive sum of outer products), so negative ones are rounding (their ``sqrt``
    would be NaN), and the eigenvectors of eigenvalues at the rounding level span a
    near-null space LAPACK may rotate freely; their ``sqrt(lam) ~ 1e-8 sqrt(lam_max)``
    would carry that arbitrary rotation into the tail. Zeroing them changes ``L L^H`` by
    at most ``N eps lam_max``, the rounding error ``C`` has anyway.
    """
    lam, U = np.linalg.eigh(C)                                   # ascending
    n = C.shape[-1]
    floor = n * np.finfo(float).eps * np.maximum(lam[..., -1:], 0.0)
    s = np.sqrt(np.where(lam > floor, lam, 0.0))
    return np.matmul(U * s[..., None, :], np.conj(np.swapaxes(U, -1, -2)))


def tail_mixing(room) -> np.ndarray:
    """The mixing matrices L(f) (F, N, Q) of :class:`~sim.room.HeadRoom` ``room``'s tail
    (``L L^H = C``), on the ``n_fft_tail`` grid."""
    nt = room.n_fft_tail
    f = np.arange(nt // 2 + 1) * room.fs / nt
    f[0] = f[1] * 1e-3
    if room.tail_method == "covariance":
        return hermitian_sqrt(room.diffuse_cross_spectra(f))          # (F, N, N)
    d = room.tail_directions()
    H = np.asarray(room.head.transfer(f, d, room.tail_distance))       # (F, M, N)
    return np.transpose(H, (0, 2, 1)) * np.sqrt(d.weights / (4 * np.pi))


def tail_rir(room, hist, hbss, source, inv_q=None) -> np.ndarray:
    """The diffuse tail (N, T) of ``room`` from a ray-tracing energy histogram ``hist``
    (B, bins) in pra's units with bins of ``hbss`` samples, for a source at ``source``
    (seeds its noise). ``inv_q`` (n_bands,): the source's radiated power per octave band
    relative to an omni source (:mod:`sim.radiation.directivity`); None: omni."""
    fs, T, nt = room.fs, room.n_samples, room.n_fft_tail
    hop = nt // 4
    hist = hist / (4 * np.pi) ** 2                   # pra units (1/r) -> ours (1/(4 pi r))
    B, nb = hist.shape
    nz = np.nonzero(hist.sum(axis=0))[0]
    N = room.head.n_mics
    if nz.size == 0:
        return np.zeros((N, T))
    t_bins = (np.arange(nb) + 0.5) * hbss            # bin centres, samples
    n_frames = int(math.ceil(T / hop)) + 4
    t_frames = np.arange(n_frames) * hop             # frame centres, samples
    if room.air_absorption:
        air = room.air_coefficients()
        hist = np.broadcast_to(hist, (len(air), nb)) \
            * np.exp(-air[:, None] * room.c * t_bins[None] / fs)
        B = len(air)
    # energy per sample at the frame centres, per band (pra: linear interpolation)
    e = np.stack([np.interp(t_frames, t_bins, hist[b] / hbss, left=0.0, right=0.0)
                  for b in range(B)])                # (B, K)
    e[:, t_frames < nz[0] * hbss] = 0.0
    F = nt // 2 + 1
    if inv_q is not None and B > 1:
        e = e * np.asarray(inv_q)[:, None]           # radiated power per band
    if B == 1:
        S = np.repeat(e.T, F, axis=1)                # (K, F)
        if inv_q is not None:                        # per-band values spread over f
            g2 = band_filters(room.filter_bank, fs, nt) ** 2
            S = S * ((np.asarray(inv_q) @ g2) / g2.sum(axis=0))[None, :]
    else:
        S = e.T @ (band_filters(room.filter_bank, fs, nt) ** 2)      # (K, F)
    S *= nt                                          # E|X_f|^2 for per-sample variance
    L = room.tail_mixing()                           # (F, N, Q)
    Q = L.shape[2]
    active = np.nonzero(S.max(axis=1) > 0)[0]
    key = np.round(np.asarray(source) * 1e4).astype(np.int64) % (2 ** 32)
    rng = np.random.default_rng([room.seed, *key.tolist()])
    K = active.size
    Z = rng.standard_normal((K, F, Q, 2)).view(np.complex128)[..., 0] / np.sqrt(2)
    Z[:, 0] = 0.0
    Z[:, -1] = 0.0
    Z *= np.sqrt(S[active])[:, :, None]
    Y = np.einsum("fnq,kfq->knf", L, Z)              # (K, N, F)
    y = np.fft.irfft(Y, n=nt, axis=2)                # (K, N, nt)
    win = np.sin(np.pi * (np.arange(nt) + 0.5) / nt) ** 2
    win /= np.sqrt((win.reshape(4, hop) ** 2).sum(axis=0).mean())   # sum of squares = 1
    y *= win
    out = np.zeros((N, (n_frames + 4) * hop + nt))
    starts = t_frames[active] - nt // 2 + 2 * hop    # shifted by 2 hops to stay >= 0
    for j in range(4):                               # frames j, j+4, ... never overlap
        sel = np.nonzero((active % 4) == j)[0]
        if sel.size == 0:
            continue
        idx = (starts[sel, None] + np.arange(nt)).ravel()
        out[:, idx] += np.transpose(y[sel], (1, 0, 2)).reshape(N, -1)
    return out[:, 2 * hop:2 * hop + T]
