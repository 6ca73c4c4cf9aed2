#!/usr/bin/env python
"""Speed of the two-speaker study: the linear engine vs the naive 12-channel way.

Times

1. the full study with ``sim.study.run_study`` (all scenes of the scenario, speech
   of ``speech.duration_s`` -- 366 s -- or ``quick_duration_s`` with ``--quick``, both
   designs, fwSegSNR + SI-SDR), split into designs / RIRs / evaluation, with the cache
   state stated (``--cold`` empties a private cache first);
2. the naive way on a subset of ``--subset`` scenes: per scene, convolve each dry
   signal with each of the N RIR channels (the N-channel microphone images), add them,
   filter each of the N channels of the mixture and of the target image with each
   design's FIR filter and sum, then score with the plain metric functions
   (``sim.metrics.fwsegsnr`` / ``si_sdr``, no reference reuse) -- single process,
   RIRs and designs taken from the cache (not timed, as for the engine's evaluation);
3. the engine on the same subset, with ``--workers`` processes and in one process.

It prints the times and ratios of like with like: naive and engine each in one process
(the linear shortcut's own gain), the engine with ``--workers`` against one process
(the parallel gain), and the naive time scaled to the full grid and ideally spread over
``--workers`` processes against the full engine run with as many workers.

Usage::

    python benchmarks/experiment_speed.py [SCENARIO] [--quick] [--subset 2]
        [--workers 2] [--cold] [--skip-full]

Run it from the repository root (``python -m`` style imports).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np
from scipy.signal import oaconvolve


def naive_scene(dry_t, dry_i, rir_t, rir_i, firs, m0, fs):
    """Metrics of one scene computed the direct way (N-channel signals)."""
    from sim.metrics import fwsegsnr, si_sdr

    n = len(dry_t)
    img_t = np.stack([oaconvolve(dry_t, rir_t[k])[:n] for k in range(rir_t.shape[0])])
    img_i = np.stack([oaconvolve(dry_i, rir_i[k])[:n] for k in range(rir_i.shape[0])])
    mix = img_t + img_i
    out = {"input_db": fwsegsnr(img_t[m0], mix[m0], fs),
           "input_si_sdr_db": si_sdr(img_t[m0], mix[m0])}
    for name, h in firs.items():
        y_t = sum(oaconvolve(img_t[k], h[k])[:n] for k in range(h.shape[0]))
        y = sum(oaconvolve(mix[k], h[k])[:n] for k in range(h.shape[0]))
        out[f"{name}_db"] = fwsegsnr(y_t, y, fs)
        out[f"{name}_si_sdr_db"] = si_sdr(y_t, y)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "two_speaker.yaml"))
    p.add_argument("--quick", action="store_true", help="quick_duration_s speech")
    p.add_argument("--subset", type=int, default=2, help="scenes for the naive comparison")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--cold", action="store_true", help="start from an empty private cache")
    p.add_argument("--skip-full", action="store_true", help="only the subset comparison")
    p.add_argument("--cache", default=None, help="cache directory (default: the usual one)")
    args = p.parse_args(argv)

    from sim.cache import Cache
    from sim.evaluate.keys import direction_key
    from sim.evaluate.plan import dry_signals, study_plan
    from sim.head.base import frontmost_mic
    from sim.scenario import load_scenario
    from sim.scene import build_head
    from sim.study.engine import run_study

    sc = load_scenario(args.scenario)
    tmp = None
    if args.cold:
        tmp = Path(tempfile.mkdtemp(prefix="hr-bench-"))
        cache_dir = tmp
    else:
        cache_dir = args.cache
    print(f"scenario {sc.name}: {sc.n_scenes} scenes, "
          f"{sc.speech.quick_duration_s if args.quick else sc.speech.duration_s:g} s of speech, "
          f"{args.workers} workers, cache {'cold (empty)' if args.cold else 'as found'}")

    full_s = None
    if not args.skip_full:
        t0 = time.perf_counter()
        res = run_study(sc, quick=args.quick, progress=False, cache=Cache(cache_dir),
                        workers=args.workers)
        full_s = time.perf_counter() - t0
        t = res.timings
        print(f"[engine] full study: {full_s:.1f} s wall for {res.info['n_scenes']} scenes "
              f"(designs {t['designs_s']:.1f} s, RIRs {t['rirs_s']:.1f} s, speech "
              f"{t['speech_s']:.1f} s, evaluation {t['evaluation_s']:.1f} s; cache "
              f"{res.info['cache']['hits']} hits / {res.info['cache']['misses']} misses)")

    # -- the subset: engine vs naive ------------------------------------------------
    plan = study_plan(sc, quick=args.quick)
    picks = [s.index for s in plan.scenes[:: max(1, len(plan.scenes) // args.subset)]][:args.subset]
    keep = lambda s: s.index in picks
    t0 = time.perf_counter()
    sub = run_study(sc, quick=args.quick, progress=False, cache=Cache(cache_dir),
                    workers=args.workers, scene_filter=keep)
    eng_total = time.perf_counter() - t0
    eng_eval = sub.timings["evaluation_s"]
    print(f"[engine] subset of {len(picks)} scenes, {args.workers} workers: evaluation "
          f"{eng_eval:.2f} s ({eng_total:.2f} s with cached designs/RIRs and speech loading)")
    # the same subset in ONE process, like the naive way below: the shortcut's own gain
    sub1 = run_study(sc, quick=args.quick, progress=False, cache=Cache(cache_dir),
                     workers=1, scene_filter=keep)
    eng_eval1 = sub1.timings["evaluation_s"]
    print(f"[engine] subset of {len(picks)} scenes, 1 process: evaluation {eng_eval1:.2f} s")

    # naive: same RIRs, FIRs and dry signals (from the cache / loaded before timing)
    from sim.evaluate.designs import design_beamformers
    from sim.evaluate.keys import room_description
    from sim.evaluate.rirs import source_rirs
    from sim.scene import build_room

    head = build_head(sc)
    room = build_room(sc, head)
    cache = Cache(cache_dir)
    scenes = [s for s in plan.scenes if keep(s)]
    designs = design_beamformers(head, [s.look for s in scenes], plan.methods, fs=plan.fs,
                                 cache=cache, length=plan.fir_length,
                                 method_params=plan.method_params)
    room_params = room_description(sc, head)
    rirs = source_rirs(room, [s.target_position for s in scenes]
                       + [p for s in scenes for p in s.interferer_positions],
                       cache=cache, room_params=room_params)
    dry = dry_signals(plan)
    m0 = frontmost_mic(head)
    t0 = time.perf_counter()
    naive_rows = []
    for s in scenes:
        firs = {m: designs[(direction_key(s.look), m)].fir for m in plan.methods}
        (iname, ikey), = s.interferers
        naive_rows.append(naive_scene(dry[s.target], dry[iname], rirs[s.target_position],
                                      rirs[ikey], firs, m0, plan.fs))
    naive_s = time.perf_counter() - t0
    per_scene = naive_s / len(scenes)
    n_full = len(plan.scenes)
    print(f"[naive ] subset of {len(scenes)} scenes: {naive_s:.2f} s (1 process), "
          f"{per_scene:.2f} s per scene -> {per_scene * n_full:.0f} s for {n_full} scenes "
          f"(1 process), ~{per_scene * n_full / args.workers:.0f} s with {args.workers} "
          f"ideal processes")
    # agreement of the two ways on the subset
    got = sub.scenes.set_index(["theta_int_deg", "target_azimuth_deg", "interferer_azimuth_deg"])
    worst = 0.0
    for s, row in zip(scenes, naive_rows):
        r = got.loc[(s.theta_int_deg, s.target_azimuth_deg, s.interferer_azimuth_deg)]
        for k, v in row.items():
            worst = max(worst, abs(float(r[k]) - v))
    print(f"[check ] engine vs naive on the subset: largest difference {worst:.2e} dB")
    print(f"[ratio ] naive / engine evaluation on the subset, both in 1 process (the "
          f"linear shortcut's own gain): {naive_s / eng_eval1:.1f}x")
    print(f"[ratio ] engine 1 process / {args.workers} workers on the subset (the parallel "
          f"gain): {eng_eval1 / eng_eval:.2f}x")
    if full_s is not None:
        print(f"[ratio ] naive (scaled to {n_full} scenes, ideally spread over "
              f"{args.workers} processes) / full engine run ({args.workers} workers): "
              f"{per_scene * n_full / args.workers / full_s:.1f}x")
    if tmp is not None:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
