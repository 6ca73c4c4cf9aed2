"""Design RLSFI beamformers for a head and write FIR filters, measures and figures.

Command line::

    python -m beamforming.design --dim 1d|2d|both --look PHI_DEG THETA_DEG --wng -20 \\
        --beamwidth 20 --length 1024 --fs 16000 --out reports/design [--head default]

``--head`` is ``default`` (:func:`sim.head.sphere.default_head`) or ``sofa:PATH`` (a
measured head via ``sim.head.sofa.SofaHead``, where available).

Outputs in ``--out`` per design (``1d`` / ``2d``):

* ``rlsfi_{dim}_fir.npy`` -- (N, L) float64 FIR filters; ``rlsfi_{dim}_fir.wav`` -- the
  same as an N-channel float32 WAV at ``fs`` (channel n = microphone n);
* ``rlsfi_{dim}_measures.csv`` -- per design frequency: WNG and DI of the ideal weights
  and of the FIR filters (effective weights, modelling delay removed), WNG active flag;
* ``rlsfi_{dim}_measures_dense.csv`` -- WNG and DI of the FIR filters on a 4x denser
  frequency grid (how much the FIR approximation deviates between design bins);
* figures: ``desired.png``, ``ring_beampattern.png`` (1-D), ``beampatterns.png`` and
  ``wng_di.png`` (all designs made in the run).
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from beamforming.desired import desired_response
from beamforming.fir import fir_filters, fir_freqs, fir_response
from beamforming.measures import directivity_index, look_transfer, white_noise_gain
from beamforming.rlsfi import RLSFIDesign, design_rlsfi
from sim.geometry import DEFAULT_FS, Directions, ring_grid, sphere_grid

__all__ = ["design_beamformer", "design_grid", "fir_measures", "load_head", "main"]


def design_grid(dim: str) -> Directions:
    """The design grid: ``ring_grid(90)`` (the head's horizontal plane, theta = 90 deg,
    72 directions) for ``"1d"``, ``sphere_grid(5)`` (2522 directions) for ``"2d"``."""
    if dim == "1d":
        return ring_grid(90.0)
    if dim == "2d":
        return sphere_grid(5.0)
    raise ValueError(f"dim must be '1d' or '2d', got {dim!r}")


def design_beamformer(head, look: Directions, dim: str = "2d", wng_db: float = -20.0,
                      beamwidth_deg: float = 20.0, fs: float = DEFAULT_FS,
                      length: int = 1024, solver: str = "fast", G=None,
                      window=None) -> tuple[RLSFIDesign, np.ndarray]:
    """RLSFI design at the FIR frequencies and its FIR filters.

    Parameters
    ----------
    head : HeadModel
    look : Directions
        Look direction (length 1).
    dim : {"2d", "1d"}
        ``"2d"``: design over ``sphere_grid(5)``; ``"1d"``: over ``ring_grid(90)``,
        the horizontal plane of the head (theta = 90 deg).
    wng_db : float
        WNG lower bound, dB.
    beamwidth_deg : float
        -3 dB beamwidth of the desired response, degrees.
    fs : float
        Sampling rate, Hz.
    length : int
        FIR length L; the design frequencies are ``np.fft.rfftfreq(L, 1/fs)``.
    solver : {"fast", "cvxpy"}
    G : ndarray, shape (L/2+1, M, N), optional
        Precomputed transfers of the design grid at those frequencies.
    window : optional
        FIR window (see :func:`beamforming.fir.fir_filters`).

    Returns
    -------
    design : RLSFIDesign
    fir : ndarray, float, shape (N, L)
        Causal FIR filters with a modelling delay of L/2 samples.
    """
    grid = design_grid(dim)
    freqs = fir_freqs(length, fs)
    b = desired_response(grid, look, beamwidth_deg)
    des = design_rlsfi(head, freqs, grid, b, look, wng_db, solver=solver, G=G)
    return des, fir_filters(des.weights, fs, length, window=window)


def fir_measures(design: RLSFIDesign, fir, head, fs: float, freqs_hz, di_grid=None,
                 block: int = 128) -> dict:
    """WNG and DI (dB) of the FIR filters at any frequencies, in frequency blocks.

    Returns a dict with ``freqs_hz``, ``wng_db`` and ``di_db`` (each (F,)).
    """
    f = np.asarray(freqs_hz, dtype=float)
    di_grid = sphere_grid(5.0) if di_grid is None else di_grid
    w = fir_response(fir, f, fs)
    d = look_transfer(head, f, design.look)
    wng = white_noise_gain(w, head, f, design.look, d=d)
    di = np.empty(f.size)
    for s in range(0, f.size, block):
        sl = slice(s, s + block)
        di[sl] = directivity_index(w[sl], head, f[sl], design.look, grid=di_grid, d=d[sl])
    return dict(freqs_hz=f, wng_db=wng, di_db=di)


def load_head(spec: str, fs: float = DEFAULT_FS):
    """``"default"`` -> default rigid-sphere head; ``"sofa:PATH"`` -> ``SofaHead(PATH)``."""
    if spec == "default":
        from sim.head.sphere import default_head

        return default_head()
    if spec.startswith("sofa:"):
        try:
            from sim.head.sofa import SofaHead
        except ImportError as exc:          # pragma: no cover - depends on the project state
            raise SystemExit(f"--head sofa: needs sim.head.sofa.SofaHead ({exc})") from exc
        return SofaHead(spec[5:], fs=fs)
    raise SystemExit(f"--head must be 'default' or 'sofa:PATH', got {spec!r}")


def _write_csv(path, columns: dict):
    keys = list(columns)
    n = len(columns[keys[0]])
    with open(path, "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(keys)
        for i in range(n):
            wr.writerow([f"{columns[k][i]:.6g}" if isinstance(columns[k][i], float | np.floating)
                         else int(columns[k][i]) for k in keys])


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m beamforming.design",
                                 description="RLSFI beamformer design for a head array.")
    ap.add_argument("--dim", choices=["1d", "2d", "both"], default="both")
    ap.add_argument("--look", nargs=2, type=float, default=[90.0, 90.0],
                    metavar=("PHI_DEG", "THETA_DEG"),
                    help="look direction: azimuth phi and polar angle theta, degrees "
                         "(default 90 90, straight ahead)")
    ap.add_argument("--wng", type=float, default=-20.0, help="WNG bound, dB")
    ap.add_argument("--beamwidth", type=float, default=20.0, help="-3 dB beamwidth, deg")
    ap.add_argument("--length", type=int, default=1024, help="FIR length, samples")
    ap.add_argument("--fs", type=float, default=float(DEFAULT_FS), help="sampling rate, Hz")
    ap.add_argument("--head", default="default", help="'default' or 'sofa:PATH'")
    ap.add_argument("--solver", choices=["fast", "cvxpy"], default="fast")
    ap.add_argument("--out", default="reports/design")
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)

    import soundfile as sf

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    head = load_head(args.head, args.fs)
    look = Directions.from_degrees(*args.look)
    dims = ["1d", "2d"] if args.dim == "both" else [args.dim]
    freqs = fir_freqs(args.length, args.fs)
    dense = np.arange(4 * (freqs.size - 1) + 1) * (freqs[1] / 4)
    sg = sphere_grid(5.0)
    G_sphere = head.transfer(freqs, sg)
    designs, firs = {}, {}
    print(f"RLSFI design: look phi = {args.look[0]:g} deg, theta = {args.look[1]:g} deg, "
          f"WNG >= {args.wng:g} dB, beamwidth {args.beamwidth:g} deg, L = {args.length}, "
          f"fs = {args.fs:g} Hz, {head.n_mics} mics, solver {args.solver}")
    for dim in dims:
        G = G_sphere if dim == "2d" else None
        t0 = time.perf_counter()
        des, fir = design_beamformer(head, look, dim, args.wng, args.beamwidth, args.fs,
                                     args.length, solver=args.solver, G=G)
        t_design = time.perf_counter() - t0
        designs[f"{dim[0]}-D"], firs[dim] = des, fir
        np.save(out / f"rlsfi_{dim}_fir.npy", fir)
        sf.write(out / f"rlsfi_{dim}_fir.wav", fir.T.astype(np.float32), int(round(args.fs)),
                 subtype="FLOAT")
        di = directivity_index(des.weights, head, freqs, look, transfer=G_sphere)
        fm = fir_measures(des, fir, head, args.fs, freqs)
        _write_csv(out / f"rlsfi_{dim}_measures.csv", {
            "freq_hz": freqs, "wng_ideal_db": des.wng_db, "wng_fir_db": fm["wng_db"],
            "di_ideal_db": di, "di_fir_db": fm["di_db"], "wng_active": des.wng_active})
        fd = fir_measures(des, fir, head, args.fs, dense)
        _write_csv(out / f"rlsfi_{dim}_measures_dense.csv", {
            "freq_hz": dense, "wng_fir_db": fd["wng_db"], "di_fir_db": fd["di_db"]})
        band = (freqs >= 300) & (freqs <= 5000)
        bd = (dense >= 300) & (dense <= 5000)
        print(f"\n[{dim}] {des.weights.shape[0]} frequencies designed in {des.design_time_s:.3f} s "
              f"(solver) / {t_design:.3f} s (with transfers and FIR); WNG active at "
              f"{des.wng_active.sum()} frequencies")
        for fq in (500.0, 1000.0, 2000.0, 3000.0, 4000.0):
            k = int(np.argmin(np.abs(freqs - fq)))
            print(f"   {freqs[k]:6.0f} Hz: DI {di[k]:6.2f} dB (FIR {fm['di_db'][k]:6.2f}), "
                  f"WNG {des.wng_db[k]:6.2f} dB (FIR {fm['wng_db'][k]:6.2f})")
        print(f"   300..5000 Hz: DI {di[band].min():.2f} .. {di[band].max():.2f} dB "
              f"(max at {freqs[band][np.argmax(di[band])]:.0f} Hz, min at "
              f"{freqs[band][np.argmin(di[band])]:.0f} Hz); FIR WNG on a 4x grid >= "
              f"{fd['wng_db'][bd].min():.3f} dB (all bins: {fd['wng_db'].min():.3f} dB)")
    if not args.no_figures:
        from beamforming import figures

        figures.fig_desired(look, args.beamwidth, out / "desired.png")
        if "1-D" in designs:
            figures.fig_ring_beampattern(designs["1-D"], head, out / "ring_beampattern.png")
        figures.fig_beampatterns(designs, head, path=out / "beampatterns.png")
        k = (freqs >= 300) & (freqs <= 5000)
        figures.fig_wng_di(designs, head, out / "wng_di.png",
                           transfers={name: G_sphere[k] for name in designs})
        print(f"\nfigures and filters written to {out}/")


if __name__ == "__main__":
    main()
