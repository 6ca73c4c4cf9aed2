"""Localising 4 s of 12-channel audio on the 2522-direction grid: vectorised vs a loop.

Usage::

    python benchmarks/doa_speed.py              # goal: <= 0.5 s per estimate
    python benchmarks/doa_speed.py --repeats 7
    python benchmarks/doa_speed.py --votes      # voted estimate: per-frame vs per-mode refinement

Signal: 4 s of the built-in ``slt`` voice arriving from (azimuth 63, theta 80 deg) as a
plane wave on the default 12-microphone rigid-sphere head (its transfer functions
applied in the frequency domain), 16 kHz, band 200-4000 Hz. For SRP-PHAT and MUSIC, in
one process, one BLAS thread:

* ``estimate``: the whole :func:`sim.localize.estimate.estimate_doa` (STFT, covariances,
  spectrum on the grid, peak, refinement), median of ``--repeats`` calls after one
  warm-up call (the grid's steering vectors are computed once per head and band and
  then reused; the first call's time, with them, is printed too);
* ``spectrum``: the grid spectrum alone, vectorised
  (:mod:`sim.localize.spectra`) against a plain loop over the 2522 directions that
  evaluates the same quadratic forms ``sum_f a^H R a`` direction by direction from the
  same covariances and steering vectors; the two spectra are checked to agree to 1e-9
  before the ratio is printed.

``--votes``: two talkers (``slt`` as above, ``rms`` from azimuth 78 / theta 90 deg,
15 deg away, equal level), 4 s, two sources from the votes of 64 ms frames
(``estimate_doa(..., vote_frame_s=0.064)``, 123 frames). Side by side in one process:
``per-frame`` refines every frame's peak, weights it by the refined power and returns
the vote modes (:func:`estimate_doa_frames` + :func:`vote_modes`, what
``estimate_doa`` did before), against ``estimate_doa``, which votes with the grid peaks
and refines each mode once on its voters' pooled spectrum. Both talkers' errors and the
median time of ``--repeats`` calls of each (steering vectors of the grid cached).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sim.blas import blas_threads
from sim.geometry import Directions, sphere_grid
from sim.head.sphere import default_head
from sim.localize.estimate import estimate_doa, estimate_doa_frames, steering_cache
from sim.localize.measures import match_directions
from sim.localize.votes import vote_modes
from sim.localize.frames import spatial_covariances
from sim.localize.spectra import music_factors, music_spectrum, srp_factors, srp_spectrum
from sim.speech import speech_signal

FS = 16000
BAND = (200.0, 4000.0)


TALKERS = (("builtin:slt", 63.0, 80.0), ("builtin:rms", 78.0, 90.0))
VOTE_FRAME_S = 0.064


def signals(head, talkers=TALKERS[:1]) -> np.ndarray:
    """4 s of each talker through the head's transfer functions (plane waves), summed."""
    x = 0.0
    for voice, az, th in talkers:
        s = speech_signal(voice, FS, 4.0, seed=0)[: 4 * FS]
        s = s / np.std(s)
        f = np.fft.rfftfreq(s.size, 1 / FS)
        h = head.transfer(f, Directions.from_degrees(az, th))[:, 0, :]
        x = x + np.fft.irfft(np.fft.rfft(s)[:, None] * h, n=s.size, axis=0).T
    return x


def per_frame_votes(x, head, method, grid) -> Directions:
    """The voted estimate with every frame refined (the former ``estimate_doa``)."""
    est = estimate_doa_frames(x, FS, head, 1, method, grid, BAND, frame_s=VOTE_FRAME_S,
                              hop_s=VOTE_FRAME_S / 2)
    p = est.power[:, 0]
    weight = 1.0 - 1.0 / p if method.startswith("music") else p
    votes = np.array([d.vectors[0] for d in est.directions])
    return vote_modes(votes, weight, grid, 2)[0]


def votes_main(head, grid, repeats: int) -> None:
    x = signals(head, TALKERS)
    truth = Directions.from_degrees([t[1] for t in TALKERS], [t[2] for t in TALKERS])
    print(f"two talkers 15 deg apart, {x.shape[1] / FS:g} s, votes of "
          f"{VOTE_FRAME_S * 1e3:g} ms frames, grid {grid.n} directions, one BLAS thread")
    with blas_threads(1):
        for method in ("srp_phat", "music", "srp_phat_freefield"):
            estimate_doa(x, FS, head, 2, method, grid, BAND, vote_frame_s=VOTE_FRAME_S)
            t_old, old = timed(lambda: per_frame_votes(x, head, method, grid), repeats)
            t_new, new = timed(lambda: estimate_doa(x, FS, head, 2, method, grid, BAND,
                                                    vote_frame_s=VOTE_FRAME_S), repeats)
            e_old = match_directions(truth.vectors, old.vectors, 180.0).error_deg
            e_new = match_directions(truth.vectors, new.vectors, 180.0).error_deg
            print(f"{method:18s} per-frame {t_old:.2f} s, errors {e_old[0]:.2f} / "
                  f"{e_old[1]:.2f} deg | per-mode {t_new:.2f} s, errors {e_new[0]:.2f} / "
                  f"{e_new[1]:.2f} deg | ratio {t_old / t_new:.1f}x")


def loop_spectrum(steer, matrices, music: bool, n_sources: int = 1) -> np.ndarray:
    """The grid spectrum one direction at a time (the plain reference)."""
    F, M, N = steer.shape
    r = matrices[:, 0]
    if music:
        _, v = np.linalg.eigh(r)
        r = np.einsum("fnk,fmk->fnm", v[..., -n_sources:], v[..., -n_sources:].conj())
    out = np.empty(M)
    for d in range(M):
        a = steer[:, d, :]
        q = np.einsum("fn,fnm,fm->", a.conj(), r, a).real
        out[d] = 1.0 / max(1.0 - q / F, 1e-12) if music else q / (F * N * N)
    return out


def timed(fn, repeats: int) -> tuple[float, object]:
    times, res = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        res = fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--votes", action="store_true",
                    help="time the voted two-talker estimate, per-frame vs per-mode refinement")
    args = ap.parse_args()
    head = default_head()
    grid = sphere_grid(5.0)
    if args.votes:
        votes_main(head, grid, args.repeats)
        return
    x = signals(head)
    print(f"{x.shape[0]} channels x {x.shape[1] / FS:g} s, grid {grid.n} directions, "
          f"band {BAND[0]:g}-{BAND[1]:g} Hz, one BLAS thread")
    with blas_threads(1):
        for method, music in (("srp_phat", False), ("music", True)):
            t0 = time.perf_counter()
            first = estimate_doa(x, FS, head, 1, method, grid, BAND)
            cold = time.perf_counter() - t0
            t_est, est = timed(lambda: estimate_doa(x, FS, head, 1, method, grid, BAND),
                               args.repeats)
            cov = spatial_covariances(x, FS, BAND, phat=not music)
            steer = steering_cache(head).get(cov.freqs_hz, grid, freefield=False,
                                             normalisation="unit" if music else "phase")
            fac = music_factors(cov.matrices, 1) if music else srp_factors(cov.matrices)
            spec = music_spectrum if music else srp_spectrum
            t_vec, v = timed(lambda: spec(steer, fac)[0], args.repeats)
            t_loop, w = timed(lambda: loop_spectrum(steer, cov.matrices, music), 1)
            np.testing.assert_allclose(v, w, rtol=1e-9, atol=1e-12)
            err = float(np.rad2deg(est.angle_to(Directions.from_degrees(63.0, 80.0))[0, 0]))
            assert np.allclose(first.vectors, est.vectors)
            print(f"{method:9s} estimate {t_est:.3f} s (goal <= 0.5 s; first call with the "
                  f"steering vectors {cold:.3f} s), error {err:.2f} deg | spectrum: "
                  f"vectorised {t_vec * 1e3:.1f} ms, per-direction loop {t_loop * 1e3:.0f} ms, "
                  f"ratio {t_loop / t_vec:.0f}x")


if __name__ == "__main__":
    main()
