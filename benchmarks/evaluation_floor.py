"""The study's evaluation stage against a plain best-practice floor, side by side.

    python benchmarks/evaluation_floor.py [scenarios/two_speaker.yaml] [--quick]
        [--workers 2] [--repeat 1] [--repetitions N] [--floor-render float64 [float32]]
        [--cache DIR] [--reference-csv RESULTS_CSV]

Both sides compute every score of the study (fwSegSNR and SI-SDR of the input and of
every beamformer, every scene, every repetition: ``--repetitions`` overrides
``study.repetitions`` on both sides) from the same dry signals, RIRs and designs, with
the same number of worker processes (forked, one BLAS thread each, freed memory kept for
reuse as in the engine: :mod:`sim.allocator`):

* engine: :func:`sim.study.run_study` (designs and RIRs from the cache, warmed first;
  its ``timings["evaluation_s"]`` is the time compared);
* floor: the same arithmetic done plainly: renders in ``--floor-render`` precision
  (default the engine's, :data:`sim.evaluate.scenes.RENDER_DTYPE`; several values run
  one floor each, interleaved), each dry signal's block spectra once
  (:class:`sim.evaluate.scoring.DrySpectrum`), only the distinct renders (the
  interferers at the reference microphone are shared by all target groups, rendered
  once into shared memory), fwSegSNR with one matrix product for the
  band filters (:class:`sim.metrics.FwSegSnrReference` in float32), SI-SDR with
  float64 sums (:class:`sim.metrics.SiSdrReference`), tasks dispatched heaviest first;
  the repetitions one after the other (each its own seed's speech and room tail), the
  times added.

It prints both times, the ratio engine / floor, and the agreement of the floor's
scores with the engine's on every row (max and median absolute difference, dB). The
engine renders in :data:`sim.evaluate.scenes.RENDER_DTYPE` (float64) and analyses
fwSegSNR in float32 (:data:`sim.evaluate.scenes.ANALYSIS_DTYPE`); a float32 floor's
agreement is the error of float32 renders (each render's quiet head exact, in
float64); ``--reference-csv`` compares the engine's scores with another run's
``results.csv``. Runs alternate (engine, floors, engine, floors ...).
Only the fixed-design studies are supported (no per-scene designs, self-noise,
PESQ/STOI/ASR): the floor refuses other scenarios.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import sys
import time
from multiprocessing import shared_memory
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.allocator import keep_freed_memory  # noqa: E402
from sim.blas import limit_blas_threads  # noqa: E402
from sim.evaluate.designs import design_beamformers  # noqa: E402
from sim.evaluate.keys import direction_key, room_description  # noqa: E402
from sim.evaluate.plan import (  # noqa: E402
    column,
    dry_signals,
    repetition_plan,
    repetition_scenario,
    run_plan,
    study_repetitions,
)
from sim.evaluate.plan import (  # noqa: E402
    with_repetitions as _with_repetitions,
)
from sim.evaluate.rirs import apply_mismatch, source_rirs  # noqa: E402
from sim.evaluate.scenes import RENDER_DTYPE  # noqa: E402
from sim.evaluate.scoring import DrySpectrum, effective_response  # noqa: E402
from sim.head.base import frontmost_mic  # noqa: E402
from sim.metrics import FwSegSnrReference, SiSdrReference  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.scene import build_head, build_room  # noqa: E402
from sim.study import run_study  # noqa: E402

F32 = np.float32
_W: dict = {}          # the floor's shared work (set before forking)


def with_repetitions(scenario, repetitions: int | None):
    """The scenario with ``repetitions`` repetitions, quick or not (None: as it is)."""
    if repetitions is None:
        return scenario
    if repetitions < 1:
        raise SystemExit(f"evaluation_floor: --repetitions must be >= 1, got {repetitions}")
    return _with_repetitions(scenario, repetitions)


def study_inputs(scenario, quick: bool, cache, repetition: int = 0) -> dict:
    """Plan, dry signals, RIRs and FIRs of one repetition of the study, as the engine
    builds them (the repetition's seed: its speech, room tail and mismatch)."""
    plan = repetition_plan(run_plan(scenario, quick, None, None, self_noise=True,
                                    repetitions=True), repetition)
    if (plan.self_noise_snr_db is not None or set(plan.metrics) - {"fwsegsnr", "si_sdr"}
            or plan.reference != "image"):
        raise SystemExit("evaluation_floor: only fixed designs without self-noise, with "
                         "metrics fwsegsnr/si_sdr and study.reference: image are supported")
    scenario = repetition_scenario(scenario, repetition)
    head = build_head(scenario)
    looks = list({direction_key(s.look): s.look for s in plan.scenes}.values())
    designs = design_beamformers(head, looks, plan.methods, fs=plan.fs, cache=cache,
                                 length=plan.fir_length, method_params=plan.method_params)
    room = build_room(scenario, head)
    positions = [s.target_position for s in plan.scenes] + [
        p for s in plan.scenes for p in s.interferer_positions]
    rirs = source_rirs(room, positions, cache=cache,
                       room_params=room_description(scenario, head),
                       directivity=plan.source_directivity)
    rirs = apply_mismatch(rirs, head.n_mics, plan.mismatch, plan.seed)
    return dict(plan=plan, dry=dry_signals(plan), rirs=rirs, m0=frontmost_mic(head),
                firs={k: d.fir for k, d in designs.items()})


def _shared_render(args):
    """Phase 1: one interferer at the reference microphone, into shared memory."""
    slot, name, key = args
    buf = shared_memory.SharedMemory(name=_W["shm"])
    try:
        out = np.ndarray((len(_W["slots"]), _W["n"]), _W["dtype"], buf.buf)
        out[slot] = _W["spectra"][name].render(_W["rirs"][key][_W["m0"]], _W["n"])
    finally:
        buf.close()
    return slot


def _group(args):
    """Phase 2: every scene of one (target group, channel): [(index, col, fw, si)]."""
    channel, tname, tkey, scenes = args
    n, spectra, rirs = _W["n"], _W["spectra"], _W["rirs"]

    def response(key):
        if channel == "input":
            return rirs[key][_W["m0"]]
        return effective_response(rirs[key], _W["firs"][channel], dtype=_W["dtype"])

    y_t = spectra[tname].render(response(tkey), n)
    fw, si = FwSegSnrReference(y_t, _W["fs"], dtype=F32), SiSdrReference(y_t)
    buf = shared_memory.SharedMemory(name=_W["shm"]) if channel == "input" else None
    try:
        shared = (None if buf is None
                  else np.ndarray((len(_W["slots"]), n), _W["dtype"], buf.buf))
        prefix = "input" if channel == "input" else channel[1]
        out = []
        for idx, ((iname, ikey),) in scenes:
            y_i = (shared[_W["slots"][ikey]] if shared is not None
                   else spectra[iname].render(response(ikey), n))
            y = np.add(y_t, y_i, dtype=_W["dtype"])
            out.append((idx, prefix, fw.score(y, checked=True), si.score(y, checked=True)))
    finally:
        if buf is not None:
            buf.close()
    return out


def floor(inp: dict, workers: int, dtype=F32) -> tuple[float, dict]:
    """The floor's wall time (s) and scores ``{(scene index, column): value}``, its
    renders in ``dtype`` (the fwSegSNR analysis in float32, as the engine's)."""
    plan, dry, rirs = inp["plan"], inp["dry"], inp["rirs"]
    if any(len(s.interferers) != 1 for s in plan.scenes):
        raise SystemExit("evaluation_floor: one interferer per scene only")
    t0 = time.perf_counter()
    n = len(next(iter(dry.values())))
    longest = max(r.shape[1] for r in rirs.values()) + max(
        f.shape[1] for f in inp["firs"].values()) - 1
    dtype = np.dtype(dtype)
    spectra = {k: DrySpectrum(x, longest, dtype=dtype) for k, x in dry.items()}
    inter = sorted({i for s in plan.scenes for i in s.interferers}, key=str)
    slots = {key: j for j, (_, key) in enumerate(inter)}
    shm = shared_memory.SharedMemory(create=True,
                                     size=max(1, len(inter) * n * dtype.itemsize))
    _W.clear()
    _W.update(spectra=spectra, rirs=rirs, firs=inp["firs"], m0=inp["m0"], n=n,
              fs=plan.fs, shm=shm.name, slots=slots, dtype=dtype)
    groups: dict = {}
    for s in plan.scenes:
        groups.setdefault((s.target, s.target_position, direction_key(s.look)), []).append(
            (s.index, s.interferers))
    heavy = [((lk, m), t, k, sc) for (t, k, lk), sc in groups.items() for m in plan.methods]
    light = [("input", t, k, sc) for (t, k, _), sc in groups.items()]
    scores: dict = {}
    try:
        ctx = mp.get_context("fork")
        keep_freed_memory()                  # as the engine's processes (sim.allocator)
        with ctx.Pool(workers, initializer=limit_blas_threads, initargs=(1,)) as pool:
            first = pool.map_async(_shared_render,
                                   [(slots[key], name, key) for name, key in inter], 1)
            parts = [pool.apply_async(_group, (t,)) for t in heavy]   # heaviest first
            first.get()                          # the light tasks read phase 1's renders
            parts += [pool.apply_async(_group, (t,)) for t in light]
            for p in parts:
                for idx, prefix, fw, si in p.get():
                    scores[(idx, column(prefix, "fwsegsnr"))] = fw
                    scores[(idx, column(prefix, "si_sdr"))] = si
    finally:
        shm.close()
        shm.unlink()
        _W.clear()
    return time.perf_counter() - t0, scores


def floor_all(inps: list, workers: int, dtype) -> tuple[float, dict]:
    """:func:`floor` of every repetition's inputs, one after the other: the summed time
    and ``{(repetition, scene index, column): value}``."""
    total, scores = 0.0, {}
    for r, inp in enumerate(inps):
        t, sc = floor(inp, workers, dtype)
        total += t
        scores.update({(r, *k): v for k, v in sc.items()})
    return total, scores


def _stats(diffs: dict) -> dict:
    return {m: (max(d), statistics.median(d), len(d)) for m, d in diffs.items()}


def agreement(plan, table, scores) -> dict:
    """``{metric: (max, median, count)}`` of |floor - engine|, dB, over every row (of
    every repetition)."""
    key = {(s.theta_int_deg, s.target_azimuth_deg, s.interferer_azimuth_deg): s.index
           for s in plan.scenes}
    diffs: dict = {"fwsegsnr": [], "si_sdr": []}
    for _, row in table.iterrows():
        idx = key[(row.theta_int_deg, row.target_azimuth_deg, row.interferer_azimuth_deg)]
        for prefix in ("input",) + tuple(plan.methods):
            for m in diffs:
                got = scores[(int(row.repetition), idx, column(prefix, m))]
                diffs[m].append(abs(got - row[column(prefix, m)]))
    return _stats(diffs)


def table_agreement(plan, table, reference) -> dict:
    """``{metric: (max, median, count)}`` of |engine - reference table| (e.g. the
    ``results.csv`` of a float64 run), dB, rows matched on the scene grid."""
    keys = ["repetition", "theta_int_deg", "target_azimuth_deg", "interferer_azimuth_deg"]
    both = table.round({k: 6 for k in keys}).merge(reference.round({k: 6 for k in keys}),
                                                   on=keys, suffixes=("", "_ref"))
    if len(both) != len(table):
        raise SystemExit(f"evaluation_floor: the reference table matches {len(both)} of "
                         f"{len(table)} rows")
    diffs = {m: [abs(v) for c in ("input",) + tuple(plan.methods)
                 for v in (both[column(c, m)] - both[column(c, m) + "_ref"])]
             for m in ("fwsegsnr", "si_sdr")}
    return _stats(diffs)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", type=Path,
                    default=ROOT / "scenarios" / "two_speaker.yaml")
    ap.add_argument("--quick", action="store_true", help="speech.quick_duration_s")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1, help="alternating runs of both sides")
    ap.add_argument("--repetitions", type=int, default=None,
                    help="study.repetitions of both sides (default: the scenario's)")
    ap.add_argument("--floor-render", nargs="+", choices=["float64", "float32"],
                    default=[np.dtype(RENDER_DTYPE).name],
                    help="precision(s) of the floor's renders, one floor each (default: "
                         "the engine's)")
    ap.add_argument("--cache", type=Path, default=None,
                    help="cache directory (default $HEADROOM_CACHE or ./.cache/headroom)")
    ap.add_argument("--reference-csv", type=Path, default=None,
                    help="also compare the engine's scores with this results.csv (e.g. of "
                         "a float64 run of the same study)")
    return ap


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    import pandas as pd

    from sim.cache import Cache

    scenario = with_repetitions(load_scenario(args.scenario), args.repetitions)
    cache = Cache(args.cache)
    t0 = time.perf_counter()
    reps = study_repetitions(scenario, args.quick)       # as run_study runs them
    inps = [study_inputs(scenario, args.quick, cache, r)    # warm the cache for the engine
            for r in range(reps)]
    plan = inps[0]["plan"]
    print(f"inputs (designs, RIRs, speech) in {time.perf_counter() - t0:.1f} s; "
          f"{reps} repetition(s) x {len(plan.scenes)} scenes, "
          f"{len(next(iter(inps[0]['dry'].values())))} samples")
    t_eng, t_flo = [], {d: [] for d in args.floor_render}
    scores: dict = {}
    for rep in range(args.repeat):
        res = run_study(scenario, quick=args.quick, progress=False, cache=cache,
                        workers=args.workers)
        t_eng.append(res.timings["evaluation_s"])
        line = f"  rep {rep}: engine evaluation {t_eng[-1]:.1f} s"
        for d in args.floor_render:
            t, scores[d] = floor_all(inps, args.workers, d)
            t_flo[d].append(t)
            line += f", {d} floor {t:.1f} s (ratio {t_eng[-1] / t:.2f})"
        print(line, flush=True)
    print(f"engine evaluation: median {statistics.median(t_eng):.1f} s "
          f"(range {min(t_eng):.1f}-{max(t_eng):.1f}); {args.workers} worker process(es) "
          "on every side")
    for d, ts in t_flo.items():
        ratios = [e / f for e, f in zip(t_eng, ts)]
        ratio = statistics.median(t_eng) / statistics.median(ts)
        print(f"{d} floor: median {statistics.median(ts):.1f} s (range {min(ts):.1f}-"
              f"{max(ts):.1f}); ratio engine / floor {ratio:.2f} (medians; per run "
              f"{min(ratios):.2f}-{max(ratios):.2f}; target <= 1.3)")
        for m, (mx, med, cnt) in agreement(plan, res.scenes, scores[d]).items():
            print(f"agreement {d} floor vs engine, {m}: max {mx:.2e} dB, median {med:.2e} dB "
                  f"over {cnt} scores")
    if args.reference_csv is not None:
        ref = pd.read_csv(args.reference_csv)
        for m, (mx, med, cnt) in table_agreement(plan, res.scenes, ref).items():
            print(f"agreement engine vs {args.reference_csv.name}, {m}: max {mx:.2e} dB, "
                  f"median {med:.2e} dB over {cnt} scores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
