"""Trials per second of the Monte-Carlo batch with 1 and 2 local Dask workers.

    python benchmarks/batch_scaling.py [--trials 24] [--duration 6] [--repeat 2]

Both runs execute exactly the same trials (0 .. trials-1 of scenarios/montecarlo.yaml:
hybrid rooms, 1..3 interferers, 1024-tap designs) after a warm-up that (a) computes the
beamformer designs of those trials into the cache and (b) imports everything on every
worker, so both measure the same per-trial work: RIRs (computed, not cached:
``cache_rirs=False``), speech, 1-D / 2-D beamforming and scoring. Cluster start-up is
not timed (a fresh cluster per run, one at a time); the runs are interleaved
(1, 2, 1, 2 workers) and the best and
median are reported; the time of a run is the wall time of ``run_batch`` on a started cluster
(its design tasks are cache hits). Prints trials/s per worker count and the ratio.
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "montecarlo.yaml")
    ap.add_argument("--trials", type=int, default=24)
    ap.add_argument("--duration", type=float, default=6.0, help="speech per trial, s")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=2, help="interleaved repetitions")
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

    walls: dict = {k: [] for k in args.workers}
    per_trial: dict = {k: [] for k in args.workers}
    with tempfile.TemporaryDirectory(prefix="hr_bench_") as tmp:
        # interleaved repetitions (other load on the machine hits both alike); one
        # cluster and client at a time, started (untimed) for each run
        for rep in range(args.repeat):
            for k in args.workers:
                with LocalCluster(n_workers=k, threads_per_worker=1, processes=True,
                                  dashboard_address="127.0.0.1:0", host="127.0.0.1") as cl, \
                        Client(cl) as c:
                    c.wait_for_workers(k)
                    c.run(_warm_imports)
                    t = time.perf_counter()
                    res = batch.run_batch(sc, Path(tmp) / f"w{k}_{rep}", trials=args.trials,
                                          client=c, cache_dir=cache, cache_rirs=False,
                                          progress=False, write_report=False)
                    wall = time.perf_counter() - t
                assert not res.failed and len(res.ran) == args.trials, res.failed
                assert res.designs["recomputed"] == 0, res.designs
                walls[k].append(wall)
                per_trial[k].append(float(res.table["elapsed_s"].mean()))
                print(f"  rep {rep}: {k} worker(s): {args.trials} trials in {wall:.2f} s = "
                      f"{args.trials / wall:.3f} trials/s (mean {per_trial[k][-1]:.2f} s of "
                      "compute per trial on a worker)", flush=True)
    rates = {k: args.trials / min(w) for k, w in walls.items()}
    for k in args.workers:
        print(f"{k} worker(s): best {rates[k]:.3f} trials/s, median "
              f"{args.trials / statistics.median(walls[k]):.3f} trials/s")
    if 1 in rates and 2 in rates:
        med = {k: args.trials / statistics.median(walls[k]) for k in (1, 2)}
        print(f"ratio 2 workers / 1 worker: {rates[2] / rates[1]:.2f} (best runs), "
              f"{med[2] / med[1]:.2f} (medians); cpu count {os.cpu_count()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
