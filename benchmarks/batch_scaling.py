"""Trials per second of the Monte-Carlo batch with 1 and 2 local Dask workers.

    python benchmarks/batch_scaling.py [--trials 24] [--duration 6] [--repeat 2]
        [--workers 1 2] [--render float64 [float32]]

Both runs execute exactly the same trials (0 .. trials-1 of scenarios/montecarlo.yaml:
hybrid rooms, 1..3 interferers, 1024-tap designs) after a warm-up that (a) computes the
beamformer designs of those trials into the cache and (b) imports everything on every
worker, so both measure the same per-trial work: RIRs (computed, not cached:
``cache_rirs=False``), speech, 1-D / 2-D beamforming and scoring. Cluster start-up is
not timed (a fresh cluster per run, one at a time); the runs are interleaved
(1, 2, 1, 2 workers) and the best and
median are reported; the time of a run is the wall time of ``run_batch`` on a started cluster
(its design tasks are cache hits). Prints trials/s per worker count and the ratio.

``--render float64 float32`` also interleaves the precision of the renders
(:data:`sim.evaluate.scenes.RENDER_DTYPE`, float64 by default, set on every worker
before the run) and prints the ratio float32 / float64 at each worker count. Run it
with ``PYTHONPATH=.`` so that the workers import this tree (it prints which).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _warm_imports():
    import scipy.signal  # noqa: F401

    import sim.batch  # noqa: F401
    import sim.metrics  # noqa: F401
    import sim.room  # noqa: F401
    import sim.study  # noqa: F401
    return os.getpid()


def _set_render_dtype(name: str) -> str:
    """Set :data:`sim.evaluate.scenes.RENDER_DTYPE` in this process (run on a worker);
    returns the module's file (the tree the worker imports: run with PYTHONPATH=.)."""
    import numpy as np

    import sim.evaluate.scenes

    sim.evaluate.scenes.RENDER_DTYPE = np.dtype(name)
    return sim.evaluate.scenes.__file__


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "montecarlo.yaml")
    ap.add_argument("--trials", type=int, default=24)
    ap.add_argument("--duration", type=float, default=6.0, help="speech per trial, s")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=2, help="interleaved repetitions")
    ap.add_argument("--render", nargs="+", default=["float64"], choices=["float64", "float32"],
                    help="precision(s) of the renders, interleaved (default float64, the "
                         "engine's RENDER_DTYPE)")
    ap.add_argument("--cache", type=Path, default=None,
                    help="cache directory (default $HEADROOM_CACHE or ./.cache/headroom)")
    args = ap.parse_args(argv)

    import yaml
    from distributed import Client, LocalCluster

    from sim import batch
    from sim.scenario import parse_scenario

    d = yaml.safe_load(args.scenario.read_text())
    d["montecarlo"]["duration_s"] = float(args.duration)
    sc = parse_scenario(d, base_dir=args.scenario.parent, source=str(args.scenario))
    cache = None if args.cache is None else str(args.cache.resolve())

    t0 = time.perf_counter()
    looks = sorted({batch.look_of(batch.trial_params(sc, i)) for i in range(args.trials)})
    recomputed = 0
    for lk in looks:
        for m in sc.beamformer.names:
            recomputed += batch.design_task(batch.BatchWork(sc, cache), (lk, m))["recomputed"]
    print(f"warm-up: {len(looks)} looks x {len(sc.beamformer.names)} methods "
          f"({recomputed} computed, the rest cached) in {time.perf_counter() - t0:.1f} s")

    runs = [(k, r) for k in args.workers for r in args.render]
    walls: dict = {run: [] for run in runs}
    per_trial: dict = {run: [] for run in runs}
    with tempfile.TemporaryDirectory(prefix="hr_bench_") as tmp:
        # interleaved repetitions (other load on the machine hits both alike); one
        # cluster and client at a time, started (untimed) for each run
        for rep in range(args.repeat):
            for k, render in runs:
                with LocalCluster(n_workers=k, threads_per_worker=1, processes=True,
                                  dashboard_address="127.0.0.1:0", host="127.0.0.1") as cl, \
                        Client(cl) as c:
                    c.wait_for_workers(k)
                    c.run(_warm_imports)
                    files = set(c.run(_set_render_dtype, render).values())
                    if rep == 0:
                        print(f"  workers import {sorted(files)}")
                    t = time.perf_counter()
                    res = batch.run_batch(sc, Path(tmp) / f"w{k}_{render}_{rep}",
                                          trials=args.trials,
                                          client=c, cache_dir=cache, cache_rirs=False,
                                          progress=False, write_report=False)
                    wall = time.perf_counter() - t
                assert not res.failed and len(res.ran) == args.trials, res.failed
                assert res.designs["recomputed"] == 0, res.designs
                walls[(k, render)].append(wall)
                per_trial[(k, render)].append(float(res.table["elapsed_s"].mean()))
                print(f"  rep {rep}: {k} worker(s), {render} renders: {args.trials} trials in "
                      f"{wall:.2f} s = {args.trials / wall:.3f} trials/s (mean "
                      f"{per_trial[(k, render)][-1]:.2f} s of compute per trial on a worker)",
                      flush=True)
    _summary(args, walls)
    return 0


def _summary(args, walls: dict) -> None:
    """Best and median trials/s of every (workers, render) and their ratios."""
    best = {run: args.trials / min(w) for run, w in walls.items()}
    med = {run: args.trials / statistics.median(w) for run, w in walls.items()}
    for (k, render) in walls:
        print(f"{k} worker(s), {render} renders: best {best[(k, render)]:.3f} trials/s, "
              f"median {med[(k, render)]:.3f} trials/s")
    for render in args.render:
        if (1, render) in best and (2, render) in best:
            print(f"ratio 2 workers / 1 worker ({render}): "
                  f"{best[(2, render)] / best[(1, render)]:.2f} (best runs), "
                  f"{med[(2, render)] / med[(1, render)]:.2f} (medians); "
                  f"cpu count {os.cpu_count()}")
    for k in args.workers:
        if (k, "float32") in best and (k, "float64") in best:
            print(f"ratio float32 / float64 renders at {k} worker(s): "
                  f"{best[(k, 'float32')] / best[(k, 'float64')]:.2f} (best runs), "
                  f"{med[(k, 'float32')] / med[(k, 'float64')]:.2f} (medians)")


if __name__ == "__main__":
    sys.exit(main())
