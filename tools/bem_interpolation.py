"""How well do BEM transfer functions interpolate between solved frequencies?

For each shipped mesh (``--meshes``, the EARS microphones projected onto it), solve
directly at every multiple of ``--fine-step`` up to ``--fmax`` (200 Fibonacci
directions, plane waves and a source at 1.1 m), then for each candidate grid (every
``--steps`` Hz, and MeshHead's default grid) and stencil order interpolate
(:func:`sim.head.freq_interp.interpolate`, the code :class:`sim.head.mesh.MeshHead`
runs) from that grid's nodes alone to the fine frequencies between them, and
compare with the direct solves there: error energy over reference energy, dB, over
all directions and microphones, per frequency; the table gives its maximum and median
over the checked frequencies (those from ``--fmin`` whose whole stencil was solved).

For scale: the discretisation error of the 1280-triangle sphere against the analytic
series is -63 to -45 dB at 250-2000 Hz (``tests/test_mesh_head.py``).

``PYTHONPATH=. nice python tools/bem_interpolation.py --out reports/head/bem_interpolation.csv``

The solves go to the cache (``$HEADROOM_CACHE``), so a rerun, and the study's later
solves at the same frequencies, take them from there.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pandas as pd

from sim.cli import Parser, run_cli
from sim.geometry import fibonacci_grid
from sim.head.bem_solve import field_from_densities
from sim.head.factory import make_head
from sim.head.freq_interp import grid_nodes, interpolate
from sim.head.mesh import DEFAULT_FREQ_GRID_HZ

#: Source distances checked, m (inf: plane waves).
DISTANCES_M = (np.inf, 1.1)


def direct(head, freqs, dirs, distance) -> dict:
    """{f: (M, N) transfer} solved at each frequency (no interpolation)."""
    r = None if np.isinf(distance) else np.full(dirs.n, distance)
    out = {}
    for f in freqs:
        band, z = head.densities(float(f))
        v, fc = head.band_mesh(band)
        out[float(f)] = field_from_densities(v, fc, z, float(f), head.c, dirs.vectors, r)
    return out


def errors_db(values: dict, nodes: np.ndarray, order: int, fmin: float, plane: bool):
    """(frequencies, error dB) of the interpolation from ``nodes`` to the solved
    frequencies off them, from ``fmin``, whose whole stencil was solved."""
    from sim.head.freq_interp import stencil

    on = set(np.round(nodes, 6))
    # only frequencies with a centred stencil: order / 2 nodes above them
    top = nodes[-(order // 2)] if nodes.size >= order // 2 else -np.inf
    cand = [f for f in values if round(f, 6) not in on and fmin <= f < top]
    if not cand or nodes.size + (order // 2 if plane else 0) < order:
        return np.array([]), np.array([])
    index, _ = stencil(cand, nodes, order, plane)
    test = [f for f, ks in zip(cand, index)
            if all(k == 0 or float(nodes[abs(k) - 1]) in values for k in ks)]
    if not test:
        return np.array([]), np.array([])
    est = interpolate(test, nodes, order, lambda f: values[float(f)], values[test[0]].shape,
                      static_limit=plane)
    ref = np.stack([values[float(f)] for f in test])
    err = np.sum(np.abs(est - ref) ** 2, axis=(1, 2)) / np.sum(np.abs(ref) ** 2, axis=(1, 2))
    return np.asarray(test), 10 * np.log10(err)


def main(argv=None) -> int:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", nargs="+", default=["sphere", "head_torso"])
    ap.add_argument("--fine-step", type=float, default=31.25, help="Hz (default 31.25)")
    ap.add_argument("--fmin", type=float, default=0.0,
                    help="lowest checked frequency, Hz (default 0: from the first)")
    ap.add_argument("--fmax", type=float, default=2000.0, help="Hz (default 2000)")
    ap.add_argument("--steps", type=float, nargs="+", default=[62.5, 125, 250, 500])
    ap.add_argument("--orders", type=int, nargs="+", default=[4, 6])
    ap.add_argument("--out", default=None, help="CSV of the table (default: print only)")
    args = ap.parse_args(argv)
    def off_grid(s):
        return abs(s / args.fine_step - round(s / args.fine_step)) > 1e-9 \
            or s < 2 * args.fine_step

    for s in args.steps:
        if off_grid(s):
            ap.error(f"--steps: {s:g} Hz is not a multiple (>= 2) of --fine-step "
                     f"{args.fine_step:g} Hz")
    # the default grid is checked where its steps are (its coarse step alone above change)
    default_ok = not any(off_grid(s) for s in DEFAULT_FREQ_GRID_HZ)
    dirs = fibonacci_grid(200)
    freqs = args.fine_step * np.arange(1, int(round(args.fmax / args.fine_step)) + 1)
    lo = args.fmin - max(args.orders) // 2 * max(args.steps)     # the stencils' reach
    freqs = freqs[freqs >= lo]
    rows = []
    for name in args.meshes:
        # direct solves at every fine frequency (no grid), the same cache entries
        # (built from the positions as given, so that they project identically)
        shipped = make_head("mesh", mesh_path=name, layout="ears")
        head = dataclasses.replace(shipped, mic_positions_m=shipped.mics.given_m,
                                   freq_grid_hz=None)
        t0 = time.perf_counter()
        head.solve(freqs)
        t_solve = time.perf_counter() - t0
        print(f"{name}: {len(head.faces)} triangles, {freqs.size} frequencies solved or "
              f"cached in {t_solve:.0f} s", flush=True)
        for dist in DISTANCES_M:
            values = direct(head, freqs, dirs, dist)
            top = max(values)
            grids = [(f"every {s:g} Hz", s * np.arange(1, int(top / s) + 1))
                     for s in args.steps]
            g = DEFAULT_FREQ_GRID_HZ
            if default_ok:
                nodes = grid_nodes(top, g, 2)
                grids.append((f"default: {g[0]:g} Hz to {g[1]:g} Hz, {g[2]:g} Hz above",
                              nodes[nodes <= top]))
            for grid_name, nodes in grids:
                for order in args.orders:
                    f, e = errors_db(values, nodes, order, args.fmin, bool(np.isinf(dist)))
                    if not f.size:
                        continue
                    rows.append(dict(mesh=name, triangles=len(head.faces),
                                     distance_m=dist, grid=grid_name, order=order,
                                     n_checked=f.size, f_checked_min_hz=f.min(),
                                     f_checked_max_hz=f.max(),
                                     error_max_db=round(float(e.max()), 1),
                                     error_median_db=round(float(np.median(e)), 1),
                                     f_worst_hz=float(f[np.argmax(e)])))
                    print("  " + ", ".join(f"{k}={v}" for k, v in rows[-1].items()),
                          flush=True)
    table = pd.DataFrame(rows)
    if args.out:
        from sim.stable_files import write_csv

        write_csv(table, args.out, index=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(run_cli(main, prog="tools/bem_interpolation.py"))
