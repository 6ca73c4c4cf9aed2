"""Where the study's array leaves the gap: the EARS head (LOCATA benchmark2) as a sphere.

``python tools/ears_gap.py [--part fit,placement,di,radii,cues]`` prints, for the figures
in ``docs/measurements.md`` (section *The study's array*):

* ``fit``: the algebraic and the geometric sphere fit of the positions file;
* ``placement``: projected vs exact-radius microphones: the transfer functions' difference
  on the 5-deg sphere grid and the DI of both RLSFI designs (and of the projected head's
  2-D design applied to the exact head);
* ``di``: the fraction of the design frequencies in 300..5000 Hz where the design's DI
  exceeds 11 dB (1-D and 2-D), for ``nao_like`` and ``ears``;
* ``radii``: the same fraction over sphere radii between the nearest and the farthest
  microphone (the spread of spheres that fit the positions);
* ``cues``: ITD and ILD of a rigid sphere through the MIT KEMAR's ear positions against
  the measured KEMAR HRTFs (``../shared/data/hrtf``), horizontal plane: how far a sphere
  is from a real head's interaural cues.

Designs use the study's settings (WNG >= -20 dB, 20 deg beamwidth, 5 deg grid), the
look straight ahead, the FIR grid of L = 1024 at 16 kHz restricted to 300..5000 Hz.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from beamforming.fir import fir_freqs
from beamforming.measures import directivity_index
from beamforming.registry import design_weights
from sim.blas import blas_threads
from sim.cli import Parser, run_cli
from sim.geometry import FRONT, sphere_grid
from sim.head import RigidSphereHead, SofaHead
from sim.head.factory import EARS_POSITIONS, SHARED_DATA_DIR, layout_head
from sim.head.measured import fit_sphere, fit_sphere_algebraic, read_positions

PARTS = ("fit", "placement", "di", "radii", "cues")
BAND = (300.0, 5000.0)
DI_TARGET_DB = 11.0
KEMAR = SHARED_DATA_DIR / "hrtf" / "mit_kemar_normal_pinna.sofa"


def band_freqs() -> np.ndarray:
    f = fir_freqs(1024, 16000)
    return f[(f >= BAND[0]) & (f <= BAND[1])]


def designs(head, freqs, grid, G):
    """DI (dB) of rlsfi_1d and rlsfi_2d for ``head`` (transfers ``G`` on ``grid``)."""
    out = {}
    for m in ("rlsfi_1d", "rlsfi_2d"):
        t0 = time.perf_counter()
        w = design_weights(m, head, freqs, FRONT)
        out[m] = (w, directivity_index(w, head, freqs, FRONT, transfer=G),
                  time.perf_counter() - t0)
    return out


def fraction_above(di) -> float:
    return 100.0 * float(np.mean(di > DI_TARGET_DB))


def part_fit():
    pf = read_positions(EARS_POSITIONS)
    for name, fit in (("algebraic", fit_sphere_algebraic(pf.positions_m)),
                      ("geometric", fit_sphere(pf.positions_m))):
        print(f"{name:9s} fit: centre {np.round(1e3 * fit.centre_m, 2)} mm, radius "
              f"{1e3 * fit.radius_m:.2f} mm, residuals rms {1e3 * fit.rms_m:.2f} mm, "
              f"max {1e3 * fit.max_abs_m:.2f} mm")
    head = layout_head("ears")
    rel = pf.positions_m - fit_sphere(pf.positions_m).centre_m
    dev = np.linalg.norm(head.mic_positions_m - rel, axis=1)
    print(f"projected head vs file (after the fitted translation): max {1e3 * dev.max():.2f}"
          f" mm; x < 0: {int(np.sum(rel[:, 0] < 0))} of {len(rel)} (file frame: "
          f"{int(np.sum(pf.positions_m[:, 0] < 0))})")


def part_placement(freqs, grid):
    proj, exact = layout_head("ears"), layout_head("ears", placement="exact")
    t0 = time.perf_counter()
    gp = proj.transfer(freqs, grid)
    t1 = time.perf_counter()
    ge = exact.transfer(freqs, grid)
    t2 = time.perf_counter()
    print(f"transfers (F={freqs.size}, M={grid.n}, N=12): project {t1 - t0:.2f} s, exact "
          f"{t2 - t1:.2f} s")
    err = np.abs(ge - gp) / np.abs(gp)
    ratio_db = 20 * np.log10(np.abs(ge) / np.abs(gp))
    dphase = np.rad2deg(np.abs(np.angle(ge / gp)))
    for lo, hi in ((300, 1000), (1000, 2000), (2000, 5000)):
        k = (freqs >= lo) & (freqs < hi)
        print(f"  {lo}-{hi} Hz: |dH|/|H| median {np.median(err[k]):.3f} max "
              f"{err[k].max():.3f}; level diff max {np.abs(ratio_db[k]).max():.2f} dB; "
              f"phase diff median {np.median(dphase[k]):.1f} max {dphase[k].max():.1f} deg")
    dp, de = designs(proj, freqs, grid, gp), designs(exact, freqs, grid, ge)
    for m in dp:
        print(f"  {m}: DI > {DI_TARGET_DB:g} dB over {fraction_above(dp[m][1]):.1f} % "
              f"(project) / {fraction_above(de[m][1]):.1f} % (exact); mean DI "
              f"{dp[m][1].mean():.2f} / {de[m][1].mean():.2f} dB; max |DI diff| "
              f"{np.abs(dp[m][1] - de[m][1]).max():.2f} dB")
    cross = directivity_index(dp["rlsfi_2d"][0], exact, freqs, FRONT, transfer=ge)
    print(f"  rlsfi_2d designed on 'project', applied to 'exact': mean DI {cross.mean():.2f} "
          f"dB, > {DI_TARGET_DB:g} dB over {fraction_above(cross):.1f} %")


def part_di(freqs, grid):
    for name in ("nao_like", "ears"):
        head = layout_head(name)
        d = designs(head, freqs, grid, head.transfer(freqs, grid))
        print(f"{name:8s} ({head.describe()}): " + "; ".join(
            f"{m} DI > {DI_TARGET_DB:g} dB over {fraction_above(v[1]):.1f} % (mean "
            f"{v[1].mean():.2f} dB, design {v[2]:.1f} s)" for m, v in d.items()))


def part_radii(freqs, grid):
    pf = read_positions(EARS_POSITIONS)
    fit = fit_sphere(pf.positions_m)
    r = np.linalg.norm(pf.positions_m - fit.centre_m, axis=1)
    print(f"  microphone distances from the fitted centre: {1e3 * r.min():.1f} .. "
          f"{1e3 * r.max():.1f} mm (median {1e3 * np.median(r):.1f})")
    for a in (r.min(), np.median(r), fit.radius_m, r.max()):
        head = layout_head("ears", radius_m=float(a))
        w = design_weights("rlsfi_2d", head, freqs, FRONT)
        di = directivity_index(w, head, freqs, FRONT, grid=grid)
        print(f"  a = {1e3 * a:.1f} mm: rlsfi_2d DI > {DI_TARGET_DB:g} dB over "
              f"{fraction_above(di):.1f} %, mean {di.mean():.2f} dB")


def cues(H, f, lo=200.0, hi=1500.0):
    """ITD (s, left leading > 0) from the interaural phase slope over lo..hi Hz, and ILD
    (dB, left over right) per octave band; ``H`` (F, M, 2) with columns (left, right)."""
    k = (f >= lo) & (f <= hi)
    phase = np.unwrap(np.angle(H[k, :, 0] * np.conj(H[k, :, 1])), axis=0)
    omega = 2 * np.pi * f[k]
    itd = np.array([np.polyfit(omega, phase[:, m], 1)[0] for m in range(H.shape[1])])
    ild = {}
    for b0 in (500.0, 1000.0, 2000.0, 4000.0):
        kb = (f >= b0) & (f < 2 * b0)
        p = np.mean(np.abs(H[kb]) ** 2, axis=0)
        ild[b0] = 10 * np.log10(p[:, 0] / p[:, 1])
    return itd, ild


def part_cues():
    if not KEMAR.is_file():
        print(f"skipped: {KEMAR} not found")
        return
    kemar = SofaHead(KEMAR, fs=16000)
    left = int(np.argmin(kemar.mic_positions_m[:, 0]))
    order = [left, 1 - left]
    horiz = np.abs(kemar.directions.theta_deg - 90.0) < 0.5
    dirs = kemar.directions[np.flatnonzero(horiz)]
    ear_r = np.linalg.norm(kemar.mic_positions_m, axis=1)
    sphere = RigidSphereHead.from_positions(kemar.mic_positions_m[order], radius=None,
                                            rtol=1e-3, source_distance=
                                            kemar.measurement_distance)
    f = np.arange(1, 513) * 15.625
    itd_k, ild_k = cues(kemar.transfer(f, dirs)[:, :, order], f)
    itd_s, ild_s = cues(sphere.transfer(f, dirs), f)
    print(f"KEMAR ears at {np.round(1e3 * ear_r, 1)} mm from the centre; sphere radius "
          f"{1e3 * sphere.radius:.1f} mm; {dirs.n} horizontal directions at "
          f"{kemar.measurement_distance:g} m")
    d = 1e6 * (itd_s - itd_k)
    rms = float(np.sqrt(np.mean(d ** 2)))
    print(f"ITD (200-1500 Hz phase slope): KEMAR max {1e6 * np.abs(itd_k).max():.0f} us, "
          f"sphere max {1e6 * np.abs(itd_s).max():.0f} us; sphere - KEMAR rms {rms:.0f} us, "
          f"max |.| {np.abs(d).max():.0f} us")
    ears = layout_head("ears", source_distance=kemar.measurement_distance)
    pair = [int(np.argmin(ears.mic_positions_m[:, 0])), int(np.argmax(ears.mic_positions_m[:, 0]))]
    ears_pair = RigidSphereHead(ears.radius, ears.mic_directions[pair], ears.source_distance)
    itd_e, ild_e = cues(ears_pair.transfer(f, dirs), f)
    print(f"EARS sphere, leftmost/rightmost pair (LOCATA mics {pair[0] + 1}, {pair[1] + 1}, "
          f"{1e3 * np.ptp(ears.mic_positions_m[pair, 0]):.0f} mm apart in x): ITD max "
          f"{1e6 * np.abs(itd_e).max():.0f} us, ILD 4-8 kHz max "
          f"{np.abs(ild_e[4000.0]).max():.1f} dB")
    for b0 in ild_k:
        e = ild_s[b0] - ild_k[b0]
        print(f"ILD {b0:g}-{2 * b0:g} Hz: KEMAR max {np.abs(ild_k[b0]).max():.1f} dB, sphere "
              f"max {np.abs(ild_s[b0]).max():.1f} dB; sphere - KEMAR rms "
              f"{np.sqrt(np.mean(e ** 2)):.1f} dB, max |.| {np.abs(e).max():.1f} dB")


def _main(argv=None) -> int:
    ap = Parser(prog="python tools/ears_gap.py", description=__doc__.splitlines()[0])
    ap.add_argument("--part", default=",".join(PARTS),
                    help=f"comma-separated parts ({', '.join(PARTS)}; default all)")
    parts = ap.parse_args(argv).part.split(",")
    bad = [p for p in parts if p not in PARTS]
    if bad:
        ap.error(f"--part: unknown {', '.join(bad)} (known: {', '.join(PARTS)})")
    freqs, grid = band_freqs(), sphere_grid(5.0)
    run = {"fit": part_fit, "placement": lambda: part_placement(freqs, grid),
           "di": lambda: part_di(freqs, grid), "radii": lambda: part_radii(freqs, grid),
           "cues": part_cues}
    with blas_threads(1):
        for name in parts:
            print(f"== {name}")
            t0 = time.perf_counter()
            run[name]()
            print(f"   ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(_main, prog="tools/ears_gap.py"))
