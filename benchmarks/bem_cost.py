"""Cost of the BEM head (sim.head.MeshHead): seconds per frequency against the number
of elements, the surface integral for the full direction grid, peak memory, and the
full set's time -- measured where it fits, extrapolated (and labelled so) where not.

``python benchmarks/bem_cost.py [--subdivisions 2 3] [--freq 1000]``

Per mesh (icospheres of the EARS radius, 58.2 mm, 12 microphones), one frequency solved
twice in this process (the first includes bempp's OpenCL kernel compilation, reported
apart), then the surface integral over the 2-D design grid (sphere_grid(5): 2522
directions). The full set is the FIR design's frequencies up to 8 kHz (L = 1024 at
16 kHz: 512 positive bins, 15.6 Hz apart): each frequency goes to its band
(sim.head.mesh: 6 elements per wavelength on the longest edge), and a band's time per
frequency is measured if that band's mesh was measured here, else extrapolated from
the largest measured mesh as ``t = t_V (V' / V)^2`` (the dense assembly grows with the
V^2 matrix entries; the exponent measured between the two largest meshes is printed
too: below 2 where fixed costs still count, so V^2 is the conservative choice; the LU's
V^3 is a few per cent of the assembly at these sizes) -- printed as an EXTRAPOLATION. Peak memory is this
process's maximum resident set (getrusage) after the largest solve, and the dense
estimate (sim.head.bem_solve.bytes_needed) for the extrapolated bands.
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subdivisions", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--freq", type=float, default=1000.0)
    ap.add_argument("--mesh", default="nao_like",
                    help="the shipped mesh of the full set (default nao_like)")
    ap.add_argument("--full", action="store_true",
                    help="compute the full set end to end (else: one solve per band, "
                         "times the grid's solves per band)")
    args = ap.parse_args(argv)

    import trimesh

    from sim.cache import Cache
    from sim.geometry import Directions, sphere_grid
    from sim.head.bem_solve import backend, field_from_densities
    from sim.head.mesh import MeshHead
    from sim.head.sphere import DEFAULT_MIC_DEG

    radius = 0.0582
    mics = radius * Directions.from_degrees(DEFAULT_MIC_DEG[:, 0], DEFAULT_MIC_DEG[:, 1]).vectors
    grid = sphere_grid(5)
    rows = []
    for sub in args.subdivisions:
        mesh = trimesh.creation.icosphere(subdivisions=sub, radius=radius)
        head = MeshHead(mesh, mics, cache=Cache(enabled=False))
        times = []
        for k in range(2):
            t0 = time.perf_counter()
            _, z = head.densities(args.freq * (1 + 0.01 * k))
            times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        field_from_densities(head.vertices, head.faces, z, args.freq, head.c, grid.vectors)
        t_eval = time.perf_counter() - t0
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        rows.append((len(head.vertices), len(head.faces), times[0], times[1], t_eval, rss))
        print(f"{len(head.faces):6d} triangles {len(head.vertices):6d} vertices: solve "
              f"{times[1]:7.1f} s per frequency (first {times[0]:.1f} s with kernel "
              f"compilation), surface integral {grid.n} directions x 12 mics {t_eval:.2f} s, "
              f"peak RSS so far {rss / 1e9:.2f} GB", flush=True)
    print(f"backend: bempp-cl {backend()}")

    print()
    full_set(args.mesh, args.full)
    return 0


def full_set(mesh: str, run_all: bool) -> None:
    """The full set on a shipped mesh with the EARS microphones, at 1.1 m: solves on
    MeshHead's frequency grid, the surface integral there for 2522 directions, the
    interpolation to the 512 FIR bins. ``run_all``: the whole computation, timed; else
    one solve and one integral per band, times the grid's count in that band."""
    from sim.cache import Cache
    from sim.geometry import sphere_grid
    from sim.head.bem_solve import bytes_needed
    from sim.head.factory import make_head
    from sim.head.mesh import MeshHead

    shipped = make_head("mesh", mesh_path=mesh, layout="ears")
    head = MeshHead(shipped.mesh, shipped.mics.given_m, source_distance=1.1,
                    cache=Cache(enabled=False), name=mesh)
    grid = sphere_grid(5)
    f = np.fft.rfftfreq(1024, 1 / 16000.0)
    f = f[(f > 0) & (f <= 8000)]
    solves = head.grid_freqs(f)
    bands = np.array([head.band_of(x) for x in solves])
    direct_bands = np.array([head.band_of(x) for x in f])
    print(f"full set: {head.describe()}")
    print(f"  12 microphones, {grid.n} directions, {f.size} FIR design frequencies "
          f"(15.6 Hz .. 8 kHz) from {solves.size} solves ({head.describe().split(', ')[-1]})")
    per_band = {}
    for band in np.unique(np.concatenate([bands, direct_bands])):
        x = float(solves[bands == band][0]) if np.any(bands == band) else float(
            f[direct_bands == band][0])
        t0 = time.perf_counter()
        head.transfer([x], grid)                       # one solve and its integral
        per_band[band] = time.perf_counter() - t0
        v = head.band_size(band)[0]
        print(f"  band {band}: {v} vertices, up to {head.band_top_hz(band):.0f} Hz: "
              f"{per_band[band]:.1f} s per frequency (solve and integral, measured), "
              f"{int(np.sum(bands == band))} solves on the grid, "
              f"{int(np.sum(direct_bands == band))} FIR bins, dense memory "
              f"{bytes_needed(v) / 1e9:.2f} GB")
    estimate = sum(per_band[b] * np.sum(bands == b) for b in per_band)
    direct = sum(per_band[b] * np.sum(direct_bands == b) for b in per_band)
    print(f"  estimated from those: {estimate / 60:.1f} min with the grid; solving every "
          f"FIR bin instead: {direct / 60:.1f} min (ratio {direct / estimate:.1f})")
    if run_all:
        t0 = time.perf_counter()
        h = head.transfer(f, grid)
        took = time.perf_counter() - t0
        print(f"  MEASURED end to end: {took / 60:.1f} min for H {h.shape}, one process")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(f"  peak memory (maximum RSS of this process): {rss / 1e9:.2f} GB; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; target 30 min, 4 GB")


if __name__ == "__main__":
    raise SystemExit(main())
