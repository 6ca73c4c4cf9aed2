"""Worker-side tasks of a batch: one design, one trial (module-level functions, run by
:class:`sim.evaluate.executor.Executor` as ``fn(work, item)``).

A trial is a one-scene plan (:func:`trial_plan`) scored by the study's own stages
(:mod:`sim.evaluate.pipeline`): whatever the study scores, a trial scores too --
sensor self-noise, microphone mismatch, per-scene methods (LCMV nulls on every
interferer, the oracle), radiating sources. A worker process keeps its heads, caches
and transfer-matrix memos (:class:`WorkerMemo`), so the head transfer matrix of a
design grid is computed once per process.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from sim.batch.draws import look_of, mc_seed, trial_params, trial_scenario
from sim.cache import Cache
from sim.evaluate.designs import TransferMemo, design_cached
from sim.evaluate.executor import Executor, worker_name
from sim.evaluate.keys import direction_key, position_key, room_description
from sim.evaluate.pipeline import eval_inputs, per_scene_stage, score_plan
from sim.evaluate.plan import StudyPlan, StudyScene, column, dry_signals, plan_manifest
from sim.evaluate.rirs import apply_mismatch, source_rirs
from sim.geometry import Directions
from sim.scenario import derive_seed
from sim.scene import build_head, build_room
from sim.signals.speech_draw import MANIFEST_COLUMNS

__all__ = ["BatchWork", "WorkerMemo", "design_task", "trial_plan", "trial_task",
           "trials_manifest"]


@dataclass(frozen=True)
class BatchWork:
    """What every task of a batch reads: the scenario, the cache directory, whether
    RIRs are cached, and (for the trials) the FIR filters ``{(look_deg, method): (N, L)}``
    of the fixed designs."""

    scenario: object
    cache_dir: str | None = None
    cache_rirs: bool = True
    firs: dict = field(default_factory=dict)


class WorkerMemo:
    """A worker process's heads (with their transfer-matrix memos) and caches."""

    heads: dict = {}
    caches: dict = {}

    @classmethod
    def head(cls, scenario) -> tuple:
        """``(head, TransferMemo)`` of the scenario's head section, built once
        (:func:`sim.scene.build_head`)."""
        key = (scenario.head.model_dump_json(), int(scenario.fs))
        if key not in cls.heads:
            head = build_head(scenario)
            cls.heads[key] = (head, TransferMemo(head))
        return cls.heads[key]

    @classmethod
    def cache(cls, cache_dir) -> Cache:
        key = None if cache_dir is None else str(cache_dir)
        if key not in cls.caches:
            cls.caches[key] = Cache(cache_dir)
        return cls.caches[key]


def design_task(work: BatchWork, item: tuple) -> dict:
    """One design ``item = (look_deg, method)`` (from the cache when possible):
    ``{"method", "look_deg", "fir", "recomputed", "seconds", "worker"}``."""
    look_deg, method = item
    t0 = time.perf_counter()
    scenario = work.scenario
    head, memo = WorkerMemo.head(scenario)
    cache = WorkerMemo.cache(work.cache_dir)
    bf = scenario.beamformer
    before = cache.stats.by_kind.get("design", {}).get("misses", 0)
    d = design_cached(
        head, Directions.from_degrees(float(look_deg[0]), float(look_deg[1])), method,
        fs=scenario.fs, length=bf.fir_length, params=bf.method_params()[method], cache=cache,
        transfer=memo)
    after = cache.stats.by_kind.get("design", {}).get("misses", 0)
    return {"look_deg": [float(look_deg[0]), float(look_deg[1])], "method": method,
            "fir": np.asarray(d.fir), "recomputed": bool(after > before),
            "seconds": time.perf_counter() - t0, "worker": worker_name()}


def _source_key(src) -> tuple:
    """The RIR key of a trial's source: its position, and its name where it radiates
    with a pattern of its own (two sources never share such a RIR)."""
    k = position_key(src.position_m)
    return k if src.directivity == "omni" else (*k, src.name)


def trial_plan(scenario, tsc, i: int) -> StudyPlan:
    """Trial ``i`` as a one-scene plan: scene index ``i``, the trial scenario ``tsc``'s
    sources, the trial's speech seeds, the scenario's methods, metrics, mismatch,
    self-noise and seed (the self-noise of scene ``i`` is drawn from it)."""
    scene = tsc.scenes()[0]
    target, interferers = scene.targets[0], scene.interferers
    seed = mc_seed(scenario)
    first = interferers[0] if interferers else None
    bf = scenario.beamformer
    st = StudyScene(
        index=int(i), theta_int_deg=float(first.theta_deg) if first else float("nan"),
        target_azimuth_deg=float(target.azimuth_deg),
        interferer_azimuth_deg=float(first.azimuth_deg) if first else float("nan"),
        target=target.name, target_position=_source_key(target),
        interferers=tuple((s.name, _source_key(s)) for s in interferers),
        look=target.direction,
        interferer_directions_deg=tuple((float(s.azimuth_deg), float(s.theta_deg))
                                        for s in interferers))
    return StudyPlan(
        name=tsc.name, fs=int(tsc.fs), seed=int(scenario.seed), scenes=[st],
        speech={s.name: s.speech for s in scene.sources},
        speech_seeds={s.name: derive_seed(seed, "speech", int(i), s.name)
                      for s in scene.sources},
        levels_db={s.name: float(s.level_db) for s in scene.sources},
        duration_s=float(scenario.montecarlo.duration_s), methods=bf.names,
        method_params=bf.method_params(), fir_length=int(bf.fir_length),
        metrics=tuple(scenario.metrics), mismatch=scenario.head.mismatch,
        self_noise_snr_db=scenario.head.self_noise_snr_db,
        noise_fields=tuple(scenario.noise),
        roles={s.name: s.role for s in scene.sources})


def trials_manifest(scenario, trials) -> pd.DataFrame:
    """``speech_manifest.csv`` of a batch: the speech of every trial in ``trials``
    (:func:`sim.evaluate.plan.plan_manifest` of its :func:`trial_plan`, what the trial
    renders), column ``repetition`` the trial index. From the draws alone (no
    rendering)."""
    parts = [plan_manifest(trial_plan(scenario, trial_scenario(scenario,
                                                                 trial_params(scenario, i)),
                                      i)).assign(repetition=int(i))
             for i in sorted(int(i) for i in trials)]
    if not parts:
        return pd.DataFrame(columns=list(MANIFEST_COLUMNS))
    return pd.concat(parts, ignore_index=True)


def trial_rirs(tsc, head, cache: Cache) -> tuple[dict, int]:
    """``{RIR key: (N, T)}`` of the trial's sources (each with its drawn directivity)
    and how many were computed rather than read from the cache."""
    room = build_room(tsc, head)
    room_params = room_description(tsc, head)
    misses0 = cache.stats.by_kind.get("rir", {}).get("misses", 0)
    rirs = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for s in tsc.scenes()[0].sources:
            got = source_rirs(room, [s.position_m], cache=cache, room_params=room_params,
                              directivity=s.directivity, facing=s.facing)
            rirs[_source_key(s)] = got[position_key(s.position_m)]
    return rirs, cache.stats.by_kind.get("rir", {}).get("misses", 0) - misses0


def trial_task(work: BatchWork, i: int) -> dict:
    """Simulate and score trial ``i``: ``{"trial", "params", "metrics", "info"}`` (plain
    JSON types except floats that may be +-inf)."""
    t0 = time.perf_counter()
    scenario = work.scenario
    p = trial_params(scenario, i)
    tsc = trial_scenario(scenario, p)
    head, memo = WorkerMemo.head(scenario)
    cache = WorkerMemo.cache(work.cache_dir) if work.cache_rirs else Cache(enabled=False)
    plan = trial_plan(scenario, tsc, i)
    rirs, rir_misses = trial_rirs(tsc, head, cache)
    rirs = apply_mismatch(rirs, head.n_mics, plan.mismatch, plan.seed)
    t1 = time.perf_counter()
    dry = dry_signals(plan)
    per = per_scene_stage(head, plan, rirs, dry, memo)
    lk = direction_key(plan.scenes[0].look)
    firs = {}
    for m in plan.methods:
        if m not in per.methods:
            firs[(lk, m)] = np.asarray(work.firs[(look_of(p), m)])
    inputs = eval_inputs(head, plan, rirs, dry, firs, per)
    got = score_plan(plan, inputs, per, Executor(workers=1))[int(i)]
    metrics = {column(c, m): got[column(c, m)] for c in ("input", *plan.methods)
               for m in plan.metrics}
    t2 = time.perf_counter()
    info = {"worker": worker_name(), "elapsed_s": t2 - t0, "rir_s": t1 - t0,
            "score_s": t2 - t1, "rir_misses": int(rir_misses), "n_samples": int(inputs.n),
            "finished_unix_s": time.time()}          # wall clock: when the worker finished
    return {"trial": int(i), "params": p, "metrics": {k: float(v) for k, v in metrics.items()},
            "info": info}
