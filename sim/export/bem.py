"""``python -m sim.head bem MESH --mics CSV --out FILE.sofa``: a mesh head's transfer
functions by the BEM, written as a SOFA file that ``head: {model: sofa}`` reads back.

The file's sampling rate is ``2 * fmax`` (so its bins reach exactly ``fmax``), its
impulse responses ``--taps`` long (``fs / taps`` Hz between their bins; the BEM solves
on :class:`~sim.head.mesh.MeshHead`'s frequency grid and interpolates between,
:mod:`sim.head.freq_interp`, unless ``--solve-every-bin``), on
the direction grid :func:`sim.geometry.sphere_grid` of ``--step-deg``. Every frequency's
surface solution goes to the cache (``$HEADROOM_CACHE``) as it is solved, so a run
that is interrupted (exit 130) or fails resumes where it stopped. ``--workers N``
solves N frequencies at once in local processes, ``--scheduler`` on a Dask cluster.
"""

from __future__ import annotations

from pathlib import Path

from sim.cli import Interrupted, Parser, run_cli

__all__ = ["main", "bem_main"]


def _parser() -> Parser:
    ap = Parser(prog="python -m sim.head bem", description=__doc__)
    ap.add_argument("mesh", type=Path, help="closed surface mesh in metres (STL, OBJ, PLY), "
                    "origin at the head centre, +y the face's direction, +z up")
    ap.add_argument("--mics", type=Path, required=True,
                    help="positions CSV (x_m, y_m, z_m in metres, head frame); each is "
                         "projected onto the mesh (at most 5 mm)")
    ap.add_argument("--out", type=Path, required=True, help="the SOFA file to write (.sofa)")
    ap.add_argument("--fmax", type=float, default=8000.0,
                    help="highest frequency, Hz; the file's sampling rate is 2 fmax "
                         "(default 8000)")
    ap.add_argument("--step-deg", type=float, default=10.0,
                    help="direction grid step, degrees, dividing 180 (default 10)")
    ap.add_argument("--taps", type=int, default=128,
                    help="impulse response length (default 128: bins 62.5 Hz apart at "
                         "fmax 8000)")
    ap.add_argument("--solve-every-bin", action="store_true",
                    help="solve at every bin instead of MeshHead's frequency grid with "
                         "interpolation between (sim.head.freq_interp; its error is "
                         "measured in reports/head/bem_interpolation.csv)")
    ap.add_argument("--distance", type=float, default=None,
                    help="source distance from the head centre, m (default: plane waves)")
    ap.add_argument("--workers", type=int, default=1,
                    help="frequencies solved at once in local processes (default 1)")
    ap.add_argument("--scheduler", default=None,
                    help="a Dask scheduler address (tcp://HOST:PORT) to solve on")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def main(argv=None) -> int:
    """Exit status 0, 2 (bad input), 130 (Ctrl-C; solved frequencies kept) or 1."""
    return run_cli(bem_main, argv, prog="sim.head bem")


def bem_main(argv=None) -> int:
    import numpy as np

    from sim.checks import writable_dir
    from sim.geometry import sphere_grid
    from sim.head.bem_solve import backend
    from sim.head.measured import read_positions
    from sim.head.mesh import MeshHead
    from sim.head.sofa_write import write_sofa

    args = _parser().parse_args(argv)
    if not (np.isfinite(args.fmax) and 0 < args.fmax <= 48000):
        raise ValueError(f"--fmax must be in (0, 48000] Hz, got {args.fmax:g}")
    if args.taps < 4 or args.taps % 2:
        raise ValueError(f"--taps must be an even integer >= 4, got {args.taps}")
    if args.out.suffix != ".sofa":
        raise ValueError(f"--out {args.out}: the file name must end in .sofa")
    try:
        directions = sphere_grid(args.step_deg)
    except ValueError as exc:
        raise ValueError(f"--step-deg {args.step_deg:g}: {str(exc).splitlines()[0]}") from None
    writable_dir(args.out.parent if str(args.out.parent) else Path("."), "--out")
    try:
        positions = read_positions(args.mics).positions_m
    except ValueError as exc:
        raise ValueError(f"--mics {str(exc).splitlines()[0]}") from None
    fs = 2.0 * args.fmax
    try:
        grid = {"freq_grid_hz": None} if args.solve_every_bin else {}
        head = MeshHead(args.mesh, positions, source_distance=args.distance, **grid)
        head.check_fmax(args.fmax, "--fmax")
    except ValueError as exc:
        raise ValueError(str(exc).splitlines()[0]) from None
    print(f"head: {head.describe()}")
    print(head.mics.report())
    freqs = np.fft.rfftfreq(args.taps, 1.0 / fs)
    plane = head.source_distance is None
    n_grid = len(head.grid_freqs(freqs, plane))
    bar = _bar(n_grid, not args.no_progress)
    object.__setattr__(head, "progress", bar)
    executor = None
    if args.workers > 1 or args.scheduler:
        from sim.evaluate.executor import Executor

        executor = Executor(args.workers, args.scheduler)
        object.__setattr__(head, "executor", executor)
    try:
        solved = head.solve(freqs, plane)
    except KeyboardInterrupt:
        raise Interrupted(f"the solved frequencies are in the cache {head.cache.directory}; "
                          "run the same command again to resume") from None
    finally:
        bar.close()
        if executor is not None:
            executor.__exit__(None, None, None)
    path = write_sofa(head, args.out, directions, fs=fs, n_taps=args.taps,
                      comment=None, title=f"headroom BEM head {head.name}")
    print(f"bempp-cl backend: {backend()}")
    print(f"solved {solved} of {n_grid} frequencies (the rest from the "
          f"cache); wrote {path}: {directions.n} directions, {head.n_mics} microphones, "
          f"{args.taps} taps at {fs:g} Hz")
    return 0


class _bar:
    """``progress(done, total)`` as a tqdm bar (nothing where disabled)."""

    def __init__(self, total, enabled):
        from sim.evaluate.progress import progress_bar

        self._bar, self._n = progress_bar(total, enabled, "BEM frequencies",
                                          unit="freq"), 0

    def __call__(self, done, total):
        if done > self._n:
            self._bar.update(done - self._n)
            self._n = done

    def close(self):
        self._bar.close()

