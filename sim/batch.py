"""Monte-Carlo batches of random scenes on Dask: ``python -m sim.batch``.

A scenario with a ``montecarlo`` section (``scenarios/README.md``) describes
distributions of the scene parameters (target direction, number and positions of the
interferers, room size, T60, head position). This module draws trial ``i`` from
``np.random.SeedSequence([seed, i, crc32(parameter name)])`` -- from the scenario seed
and the trial index alone, one stream per parameter -- so a trial's scene does not
depend on the number of workers, the order in which trials run, or on how many trials
the batch has. Each trial renders its sources through the room (:mod:`sim.room`), the
1-D / 2-D RLSFI beamformers and scores them (:func:`sim.experiment.evaluate_scene`).

Execution
---------
* Without ``--scheduler`` a :class:`distributed.LocalCluster` with ``--workers K``
  worker processes (1 thread each) is started; with ``--scheduler tcp://HOST:PORT`` the
  batch connects to a running scheduler (``dask scheduler`` / ``dask worker``).
  ``workers=0`` (API only) runs everything in this process (tests, debugging).
* **Designs** are tasks of their own, one per distinct (look direction, design): the
  target direction of every trial is snapped to the ``look_step_deg`` grid (the target
  is *placed* at the snapped direction, so the look direction is exact), the distinct
  looks of the batch are collected on the client, and each design is computed once
  (:func:`sim.experiment.design_beamformer_cached`, content-addressed on disk in
  :mod:`sim.cache`; the head transfer matrix ``G`` of each design grid is computed or
  loaded once per worker process and kept in memory). Trials receive the FIR filters
  as Dask dependencies, so a design is computed at most once per cluster even without
  a shared cache directory. ``look_step_deg: null`` designs for the exact drawn look
  (one design per trial, from the in-memory ``G``: about 1-2 s per design at
  ``fir_length`` 1024).
* **RIRs** are cached by content (room, head, position, code): a rerun or resume of
  the same trials reuses them.
* **Results** are written by the client only, one SQLite row per trial
  (``DIR/results.sqlite``, ``trial`` is the PRIMARY KEY, WAL journal, committed per
  trial): a crash or Ctrl-C loses no stored trial and can never store one twice.
  ``--resume`` runs only the trials missing from the store (the store remembers the
  scenario's fingerprint and refuses to mix scenarios).
* A worker that dies mid-trial: Dask reschedules its tasks on the other workers
  (``distributed.scheduler.allowed-failures``); a trial that still fails is resubmitted
  up to ``resubmits`` times under a new key; trials that fail for good are reported and
  the exit code is 1 (rerun with ``--resume``).

Outputs in DIR: ``results.sqlite``, ``trials.csv`` (one flat row per trial),
``summary.csv`` / ``summary.md`` (mean gain over the input and its 95 % confidence
interval, Student t, per design, metric and condition: all trials, by number of
interferers, by whether an interferer is out of the horizontal plane by more than
``elevated_threshold_deg``), ``gains.png`` (gain distributions) and
``gains_by_condition.png``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sqlite3
import sys
import time
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np
import pandas as pd
from scipy.stats import t as student

from sim.cache import Cache
from sim.experiment import (
    TransferMemo,
    apply_mismatch,
    channel_name,
    design_beamformer_cached,
    evaluate_scene,
    position_key,
    source_rirs,
)
from sim.geometry import Directions
from sim.scenario import (
    ScenarioError,
    derive_seed,
    load_scenario,
    parse_scenario,
    sample_param,
)
from sim.scene import build_head, build_room
from sim.speech import speech_signal

__all__ = [
    "BatchResult", "ResultStore", "trial_params", "trial_scenario", "design_task",
    "trial_task", "run_batch", "load_results", "summarize", "plot_gains", "main",
    "scenario_fingerprint", "look_of",
]

STORE_NAME = "results.sqlite"
#: Bump when the meaning of stored trial rows changes.
STORE_VERSION = 1


# =====================================================================================
# drawing trials
# =====================================================================================
def _mc(scenario):
    mc = getattr(scenario, "montecarlo", None)
    if mc is None:
        raise ValueError(f"scenario {scenario.name!r} has no 'montecarlo' section")
    return mc


def mc_seed(scenario) -> int:
    """The Monte-Carlo master seed: ``montecarlo.seed`` or the scenario seed."""
    mc = _mc(scenario)
    return int(mc.seed if mc.seed is not None else scenario.seed)


def _rng(seed: int, i: int, name: str) -> np.random.Generator:
    """The stream of one parameter of trial ``i``: SeedSequence([seed, i, crc32(name)])."""
    return np.random.default_rng(np.random.SeedSequence(
        [int(seed) & 0xFFFFFFFF, int(i), zlib.crc32(name.encode())]))


def _snap(az: float, th: float, step: float | None) -> tuple[float, float]:
    if step is None:
        return float(az % 360.0), float(th)
    a = (round(az / step) * step) % 360.0
    t = min(max(round(th / step) * step, 0.0), 180.0)
    return float(round(a, 9) % 360.0), float(round(t, 9))


def trial_params(scenario, i: int) -> dict:
    """The parameters of trial ``i`` (plain JSON types), from (seed, i) alone.

    Keys: ``trial``, ``seed`` (the trial's own seed: room tail), ``room_dimensions_m``,
    ``t60_s`` (None when the room is anechoic), ``head_position_m``, ``target``
    (``azimuth_deg``, ``theta_deg`` -- snapped to the look grid --, the drawn
    ``azimuth_drawn_deg`` / ``theta_drawn_deg``, ``distance_m``, ``level_db``),
    ``interferers`` (list of ``azimuth_deg, theta_deg, distance_m, level_db``),
    ``n_interferers``, ``max_elevation_deg`` (largest ``|theta - 90|`` of an
    interferer) and ``elevated`` (it exceeds ``elevated_threshold_deg``).
    """

    mc = _mc(scenario)
    seed = mc_seed(scenario)
    i = int(i)

    def draw(name, v):
        return sample_param(v, _rng(seed, i, name))

    base = scenario.room
    dims_cfg = mc.room.dimensions_m or base.dimensions_m
    dims = [draw(f"room.dimensions_m[{k}]", v) for k, v in enumerate(dims_cfg)]
    if mc.room.head_position_frac is not None:
        frac = [draw(f"room.head_position_frac[{k}]", v)
                for k, v in enumerate(mc.room.head_position_frac)]
    else:
        frac = [p / L for p, L in zip(scenario.head.position_m, base.dimensions_m)]
    head = [f * L for f, L in zip(frac, dims)]
    t60 = None
    if base.mode != "anechoic" or base.t60_s is not None or mc.room.t60_s is not None:
        t60_cfg = mc.room.t60_s if mc.room.t60_s is not None else base.t60_s
        t60 = None if t60_cfg is None else draw("room.t60_s", t60_cfg)
    t = mc.target
    az_d, th_d = draw("target.azimuth_deg", t.azimuth_deg), draw("target.theta_deg", t.theta_deg)
    az, th = _snap(az_d, th_d, mc.look_step_deg)
    target = {"azimuth_deg": az, "theta_deg": th, "azimuth_drawn_deg": az_d,
              "theta_drawn_deg": th_d, "distance_m": draw("target.distance_m", t.distance_m),
              "level_db": draw("target.level_db", t.level_db)}
    it = mc.interferers
    n = int(round(draw("interferers.count", it.count)))
    interferers = []
    for k in range(n):
        interferers.append({
            "azimuth_deg": draw(f"interferers[{k}].azimuth_deg", it.azimuth_deg) % 360.0,
            "theta_deg": draw(f"interferers[{k}].theta_deg", it.theta_deg),
            "distance_m": draw(f"interferers[{k}].distance_m", it.distance_m),
            "level_db": draw(f"interferers[{k}].level_db", it.level_db)})
    max_el = max((abs(x["theta_deg"] - 90.0) for x in interferers), default=0.0)

    return {"trial": i, "seed": derive_seed(seed, "trial", i), "room_dimensions_m": dims,
            "t60_s": t60, "head_position_m": head, "target": target,
            "interferers": interferers, "n_interferers": n,
            "max_elevation_deg": float(max_el),
            "elevated": bool(max_el > mc.elevated_threshold_deg)}


def trial_scenario(scenario, params: dict):
    """The concrete, fully validated single-scene :class:`Scenario` of one trial.

    Sources are named ``target`` and ``interferer1``, ``interferer2``, ...; the head
    sits at ``params["head_position_m"]`` of a shoebox of ``room_dimensions_m``. Every
    check of :mod:`sim.scenario` (head and sources inside the room, T60 reachable ...)
    runs again on it.
    """

    d = scenario.model_dump(mode="python")
    d.pop("montecarlo", None)
    d["seed"] = int(params["seed"])
    room = d["room"]
    room["dimensions_m"] = [float(x) for x in params["room_dimensions_m"]]
    room["mesh"] = None
    if params["t60_s"] is not None:
        room["t60_s"], room["absorption"] = float(params["t60_s"]), None
    d["head"]["position_m"] = [float(x) for x in params["head_position_m"]]
    t = params["target"]
    srcs = [{"name": "target", "role": "target", "azimuth_deg": t["azimuth_deg"],
             "theta_deg": t["theta_deg"], "distance_m": t["distance_m"],
             "level_db": t["level_db"]}]
    for k, x in enumerate(params["interferers"]):
        srcs.append({"name": f"interferer{k + 1}", "role": "interferer",
                     "azimuth_deg": x["azimuth_deg"], "theta_deg": x["theta_deg"],
                     "distance_m": x["distance_m"], "level_db": x["level_db"]})
    d["sources"] = srcs
    d["study"] = None
    return parse_scenario(d, source=f"{scenario.name}[trial {params['trial']}]")


def look_of(params: dict) -> tuple[float, float]:
    """(azimuth_deg, theta_deg) of the trial's look direction (= its target direction)."""
    return float(params["target"]["azimuth_deg"]), float(params["target"]["theta_deg"])


def scenario_fingerprint(scenario) -> str:
    """SHA-256 of the scenario minus ``montecarlo.trials`` (and the store version)."""
    d = scenario.model_dump(mode="json")
    d.get("montecarlo", {}).pop("trials", None)
    text = json.dumps({"store": STORE_VERSION, "scenario": d}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


# =====================================================================================
# worker-side tasks (top-level functions: picklable by reference)
# =====================================================================================
#: Per-process state of a worker: heads, caches, transfer-matrix memos.
_STATE: dict = {}


def _cache(cache_dir):

    key = ("cache", None if cache_dir is None else str(cache_dir))
    if key not in _STATE:
        _STATE[key] = Cache(cache_dir)
    return _STATE[key]


def _head(scenario):

    key = ("head", scenario.head.model_dump_json(), int(scenario.fs))
    if key not in _STATE:
        _STATE[key] = build_head(scenario)
    return _STATE[key]


def _transfer_memo(head, cache):

    key = ("G", id(head), id(cache))
    if key not in _STATE:
        _STATE[key] = TransferMemo(head, cache)
    return _STATE[key]


def _where() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().name)
    except Exception:  # noqa: BLE001 -- not on a worker
        return f"pid{os.getpid()}"


def design_task(scenario, look_deg: Sequence[float], dim: str, cache_dir=None) -> dict:
    """One beamformer design (from the cache when possible): ``{"fir", "recomputed", ...}``."""

    t0 = time.perf_counter()
    head = _head(scenario)
    cache = _cache(cache_dir)
    bf = scenario.beamformer
    before = cache.stats.by_kind.get("design", {}).get("misses", 0)
    d = design_beamformer_cached(
        head, Directions.from_degrees(float(look_deg[0]), float(look_deg[1])), dim,
        fs=scenario.fs, length=bf.fir_length, wng_db=bf.wng_db,
        beamwidth_deg=bf.beamwidth_deg, grid_step_deg=bf.grid_step_deg, cache=cache,
        transfer=_transfer_memo(head, cache))
    after = cache.stats.by_kind.get("design", {}).get("misses", 0)
    return {"look_deg": [float(look_deg[0]), float(look_deg[1])], "dim": dim,
            "fir": np.asarray(d.fir), "recomputed": bool(after > before),
            "seconds": time.perf_counter() - t0, "worker": _where()}


def trial_task(scenario, i: int, designs: dict, cache_dir=None, cache_rirs: bool = True) -> dict:
    """Simulate and score trial ``i``; ``designs`` maps dim -> :func:`design_task` result.

    Returns ``{"trial", "params", "metrics", "info"}`` (plain JSON types except floats
    that may be +-inf).
    """

    t0 = time.perf_counter()
    p = trial_params(scenario, i)
    tsc = trial_scenario(scenario, p)
    head = _head(scenario)
    cache = _cache(cache_dir) if cache_rirs else Cache(enabled=False)
    room = build_room(tsc, head)
    scene = tsc.scenes()[0]
    positions = {s.name: np.asarray(s.position_m, float) for s in scene.sources}
    room_params = {"room": tsc.room, "head_cfg": tsc.head, "head": head, "fs": tsc.fs,
                   "seed": tsc.seed}
    misses0 = cache.stats.by_kind.get("rir", {}).get("misses", 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        by_key = source_rirs(room, positions.values(), cache=cache, room_params=room_params)
    rir_misses = cache.stats.by_kind.get("rir", {}).get("misses", 0) - misses0
    rirs = {name: by_key[position_key(pos)] for name, pos in positions.items()}
    rirs = apply_mismatch(rirs, head.n_mics, scenario.head.mismatch, scenario.seed)
    t1 = time.perf_counter()
    mc = scenario.montecarlo
    seed = mc_seed(scenario)
    dry = {}
    for s in scene.sources:
        x = speech_signal(s.speech, tsc.fs, mc.duration_s,
                          seed=derive_seed(seed, "speech", int(i), s.name))
        dry[s.name] = x * (10.0 ** (s.level_db / 20.0) / np.sqrt(np.mean(x ** 2)))
    n = min(len(x) for x in dry.values())
    dry = {k: v[:n] for k, v in dry.items()}
    firs = {channel_name(dim): np.asarray(designs[dim]["fir"]) for dim in scenario.beamformer.designs}
    for dim in scenario.beamformer.designs:
        got = tuple(designs[dim]["look_deg"])
        if not np.allclose(got, look_of(p)):
            raise ValueError(f"trial {i}: {dim} design for look {got} but the target is at "
                             f"{look_of(p)}")
    metrics = evaluate_scene(head, None, firs, positions, dry, tsc.fs, tuple(scenario.metrics),
                             target="target", rirs=rirs, n_samples=n)
    t2 = time.perf_counter()
    info = {"worker": _where(), "elapsed_s": t2 - t0, "rir_s": t1 - t0, "score_s": t2 - t1,
            "rir_misses": int(rir_misses), "n_samples": int(n)}
    return {"trial": int(i), "params": p, "metrics": {k: float(v) for k, v in metrics.items()},
            "info": info}


# =====================================================================================
# the results store (client side only)
# =====================================================================================
class ResultStore:
    """SQLite store of finished trials: one row per trial, ``trial`` PRIMARY KEY.

    Each :meth:`add` is its own committed transaction (WAL journal, ``synchronous=FULL``),
    so a crash loses nothing that was added and a trial can never be stored twice
    (a second :meth:`add` of a stored trial is ignored and returns False).
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(str(self.path), timeout=30.0)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")
        with self.db:
            self.db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
            self.db.execute(
                "CREATE TABLE IF NOT EXISTS trials (trial INTEGER PRIMARY KEY, params TEXT NOT "
                "NULL, metrics TEXT NOT NULL, info TEXT NOT NULL, stored_at REAL NOT NULL)")
            self.db.execute(
                "CREATE TABLE IF NOT EXISTS designs (run INTEGER, dim TEXT, look_azimuth_deg REAL,"
                " look_theta_deg REAL, recomputed INTEGER, seconds REAL, worker TEXT)")

    def close(self):
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def meta(self, key: str, default=None):
        row = self.db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return default if row is None else json.loads(row[0])

    def set_meta(self, key: str, value) -> None:
        with self.db:
            self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, json.dumps(value)))

    def trials(self) -> set[int]:
        return {r[0] for r in self.db.execute("SELECT trial FROM trials")}

    def count(self) -> int:
        return int(self.db.execute("SELECT COUNT(*) FROM trials").fetchone()[0])

    def add(self, row: dict) -> bool:
        try:
            with self.db:
                self.db.execute("INSERT INTO trials VALUES (?, ?, ?, ?, ?)", (
                    int(row["trial"]), json.dumps(row["params"]), json.dumps(row["metrics"]),
                    json.dumps(row.get("info", {})), time.time()))
            return True
        except sqlite3.IntegrityError:
            return False

    def add_design(self, run: int, res: dict) -> None:
        with self.db:
            self.db.execute("INSERT INTO designs VALUES (?, ?, ?, ?, ?, ?, ?)", (
                int(run), res["dim"], res["look_deg"][0], res["look_deg"][1],
                int(res["recomputed"]), float(res["seconds"]), str(res["worker"])))

    def rows(self) -> list[dict]:
        out = []
        for t, p, m, info in self.db.execute(
                "SELECT trial, params, metrics, info FROM trials ORDER BY trial"):
            out.append({"trial": t, "params": json.loads(p), "metrics": json.loads(m),
                        "info": json.loads(info)})
        return out

    def design_stats(self) -> pd.DataFrame:
        return pd.read_sql_query("SELECT * FROM designs", self.db)


def open_store(out_dir, scenario, *, resume: bool) -> ResultStore:
    """Open (or create) the store of ``out_dir`` for ``scenario``.

    Raises ValueError when the store holds trials and ``resume`` is False, or when it
    was written for a different scenario.
    """
    store = ResultStore(Path(out_dir) / STORE_NAME)
    fp = scenario_fingerprint(scenario)
    old = store.meta("fingerprint")
    n = store.count()
    if old is not None and old != fp and n:
        store.close()
        raise ValueError(f"{store.path} holds {n} trials of a different scenario (or "
                         "different settings); use another --out directory")
    if n and not resume:
        store.close()
        raise ValueError(f"{store.path} already holds {n} trials; pass --resume to run only "
                         "the missing ones, or use another --out directory")
    store.set_meta("fingerprint", fp)
    store.set_meta("scenario", scenario.name)
    store.set_meta("scenario_path", getattr(scenario, "path", None))
    return store


# =====================================================================================
# the client
# =====================================================================================
@dataclass
class BatchResult:
    """What :func:`run_batch` did. ``table`` is :func:`load_results` of the store."""

    out_dir: Path
    n_trials: int
    ran: list                      # trial indices computed in this run
    skipped: int                   # already in the store (resume)
    failed: dict                   # trial -> error text
    designs: dict                  # {"distinct": n, "recomputed": n, "from_cache": n}
    elapsed_s: float
    trial_rate: float              # trials per second of this run (after the designs)
    table: pd.DataFrame | None = None
    summary: pd.DataFrame | None = None
    files: list = field(default_factory=list)


def _progress(total, initial, enabled, desc):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="trial", dynamic_ncols=True,
                smoothing=0.1)


def run_batch(scenario, out_dir, *, trials: int | None = None, scheduler: str | None = None,
              workers: int = 2, resume: bool = False, progress: bool = True,
              cache_dir=None, cache_rirs: bool = True, client=None, resubmits: int = 2,
              on_stored: Callable[[int, dict], None] | None = None,
              write_report: bool = True, only: Iterable[int] | None = None) -> BatchResult:
    """Run (or resume) a Monte-Carlo batch; see the module docstring.

    Parameters
    ----------
    scenario : Scenario or path
        With a ``montecarlo`` section.
    out_dir : path
        Results store and report directory.
    trials : int, optional
        Number of trials (default ``montecarlo.trials``): trials ``0 .. trials-1``.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://127.0.0.1:8786``).
    workers : int
        Local worker processes when no scheduler/client is given; 0 runs in-process.
    resume : bool
        Run only the trials missing from the store.
    cache_dir : path, optional
        Cache directory handed to the workers (default: each worker's
        ``$HEADROOM_CACHE`` or ``./.cache/headroom``).
    cache_rirs : bool
        Cache RIRs (designs are always cached).
    client : distributed.Client, optional
        Use this client (not closed here).
    on_stored : callable, optional
        ``on_stored(trial, row)`` after a trial is committed (tests, monitoring).
    only : iterable of int, optional
        Restrict the run to these trial indices (within ``range(trials)``).
    """

    t_start = time.perf_counter()
    if isinstance(scenario, (str, os.PathLike)):

        scenario = load_scenario(scenario)
    mc = _mc(scenario)
    if scenario.head.self_noise_snr_db is not None:
        raise NotImplementedError("head.self_noise_snr_db: sensor self-noise is not supported "
                                  "by the batch engine (it exploits linearity); set it to null")
    n_trials = int(trials if trials is not None else mc.trials)
    if n_trials < 1:
        raise ValueError(f"--trials must be >= 1 (got {n_trials})")
    out_dir = Path(out_dir)
    cache_dir = None if cache_dir is None else str(Path(cache_dir).resolve())
    store = open_store(out_dir, scenario, resume=resume)
    run_id = int(store.meta("runs", 0)) + 1
    store.set_meta("runs", run_id)
    store.set_meta("n_trials", max(n_trials, int(store.meta("n_trials", 0) or 0)))
    done = store.trials()
    wanted = range(n_trials) if only is None else sorted(set(int(i) for i in only) & set(range(n_trials)))
    todo = [i for i in wanted if i not in done]
    skipped = len([i for i in wanted if i in done])
    params = {i: trial_params(scenario, i) for i in todo}
    looks = sorted({look_of(p) for p in params.values()})
    dims = list(scenario.beamformer.designs)
    failed: dict = {}
    dstats = {"distinct": len(looks) * len(dims), "recomputed": 0, "from_cache": 0}
    bar = _progress(len(wanted), skipped, progress and bool(todo), f"{scenario.name}")
    ran: list[int] = []
    t_designs = time.perf_counter()

    def stored(row):
        if store.add(row):
            ran.append(int(row["trial"]))
            if bar is not None:
                bar.update(1)
            if on_stored is not None:
                on_stored(int(row["trial"]), row)

    def design_done(res):
        store.add_design(run_id, res)
        dstats["recomputed" if res["recomputed"] else "from_cache"] += 1

    own_cluster = own_client = None
    try:
        if not todo:
            pass
        elif client is None and scheduler is None and int(workers) == 0:
            # in-process: the same tasks, no Dask
            des = {}
            for lk in looks:
                for dim in dims:
                    des[(lk, dim)] = design_task(scenario, lk, dim, cache_dir)
                    design_done(des[(lk, dim)])
            t_designs = time.perf_counter()
            for i in todo:
                lk = look_of(params[i])
                try:
                    stored(trial_task(scenario, i, {d: des[(lk, d)] for d in dims},
                                      cache_dir, cache_rirs))
                except Exception as exc:  # noqa: BLE001 -- reported, rerun with --resume
                    failed[i] = f"{type(exc).__name__}: {exc}"
        else:
            from distributed import Client, as_completed

            if client is None:
                if scheduler is not None:
                    own_client = client = Client(scheduler, timeout="30s")
                else:
                    from distributed import LocalCluster

                    own_cluster = LocalCluster(n_workers=max(1, int(workers)),
                                               threads_per_worker=1, processes=True,
                                               dashboard_address="127.0.0.1:0", host="127.0.0.1")
                    own_client = client = Client(own_cluster)
            # unique per run: a key resubmitted while the scheduler still forgets the
            # previous run's task of the same name could wait forever
            tag = f"{scenario_fingerprint(scenario)[:10]}-{os.getpid()}-{run_id}-{time.time_ns()}"
            dfut = {}
            for lk in looks:
                for dim in dims:
                    dfut[(lk, dim)] = client.submit(
                        design_task, scenario, lk, dim, cache_dir, retries=1,
                        key=f"hr-design-{tag}-{dim}-{lk[0]:g}-{lk[1]:g}")
            ac = as_completed(list(dfut.values()), with_results=True, raise_errors=False)
            kinds = {f.key: ("design", None) for f in dfut.values()}
            attempts: dict[int, int] = {}

            def submit_trial(i):
                lk = look_of(params[i])
                k = attempts.get(i, 0)
                attempts[i] = k + 1
                f = client.submit(trial_task, scenario, i, {d: dfut[(lk, d)] for d in dims},
                                  cache_dir, cache_rirs, retries=1,
                                  key=f"hr-trial-{tag}-{i}" + (f"-r{k}" if k else ""))
                kinds[f.key] = ("trial", i)
                ac.add(f)

            for i in todo:
                submit_trial(i)
            first_trial = True
            for fut, res in ac:
                kind, i = kinds.pop(fut.key, ("?", None))
                if fut.status == "error" or isinstance(res, BaseException):
                    if kind == "trial" and attempts.get(i, 0) <= resubmits:
                        submit_trial(i)
                    elif kind == "trial":
                        failed[i] = f"{type(res).__name__}: {res}"
                    else:
                        # a design that fails makes its trials fail; they report it
                        pass
                    fut.release()
                    continue
                if kind == "design":
                    design_done(res)
                    continue
                if first_trial:
                    t_designs = min(t_designs, time.perf_counter())
                    first_trial = False
                stored(res)
                fut.release()
    finally:
        if bar is not None:
            bar.close()
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()
    elapsed = time.perf_counter() - t_start
    t_run = max(time.perf_counter() - t_designs, 1e-9)
    result = BatchResult(out_dir=out_dir, n_trials=n_trials, ran=ran, skipped=skipped,
                         failed=failed, designs=dstats, elapsed_s=elapsed,
                         trial_rate=len(ran) / t_run if ran else 0.0)
    try:
        table = load_results(store)
        result.table = table
        if write_report and len(table):
            result.files, result.summary = write_outputs(table, scenario, out_dir)
    finally:
        store.close()
    return result


# =====================================================================================
# results, summary, plots
# =====================================================================================
def load_results(store_or_dir) -> pd.DataFrame:
    """One flat row per stored trial (params, metrics and gains over the input).

    Gains: ``gain_<channel>_<metric suffix>`` = channel metric - input metric, e.g.
    ``gain_rlsfi_2d_db`` (fwSegSNR) and ``gain_rlsfi_2d_si_sdr_db``.
    """
    own = not isinstance(store_or_dir, ResultStore)
    store = ResultStore(Path(store_or_dir) / STORE_NAME) if own else store_or_dir
    try:
        rows = store.rows()
    finally:
        if own:
            store.close()
    recs = []
    for r in rows:
        p = r["params"]
        rec = {"trial": r["trial"], "n_interferers": p["n_interferers"],
               "elevated": p["elevated"], "max_elevation_deg": p["max_elevation_deg"],
               "target_azimuth_deg": p["target"]["azimuth_deg"],
               "target_theta_deg": p["target"]["theta_deg"],
               "target_distance_m": p["target"]["distance_m"], "t60_s": p["t60_s"],
               "room_x_m": p["room_dimensions_m"][0], "room_y_m": p["room_dimensions_m"][1],
               "room_z_m": p["room_dimensions_m"][2],
               "interferers": json.dumps(p["interferers"]),
               "worker": r["info"].get("worker"), "elapsed_s": r["info"].get("elapsed_s")}
        rec.update(r["metrics"])
        recs.append(rec)
    df = pd.DataFrame.from_records(recs)
    if not len(df):
        return df
    for col in [c for c in df.columns if c.startswith("rlsfi_")]:
        suffix = col.split("_", 2)[2]                 # "db", "si_sdr_db", ...
        if f"input_{suffix}" in df:
            df[f"gain_{col}"] = df[col] - df[f"input_{suffix}"]
    return df


_METRIC_NAMES = {"db": "fwSegSNR", "si_sdr_db": "SI-SDR", "pesq": "PESQ", "stoi": "STOI"}


def _gain_columns(df) -> list[tuple[str, str, str]]:
    """[(column, design, metric name)] of the gain columns."""
    out = []
    for c in df.columns:
        if c.startswith("gain_rlsfi_"):
            rest = c[len("gain_rlsfi_"):]             # "2d_si_sdr_db"
            dim, suffix = rest.split("_", 1)
            out.append((c, dim, _METRIC_NAMES.get(suffix, suffix)))
    return out


def _ci(x: np.ndarray) -> tuple[float, float, float, float]:

    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return (math.nan,) * 4
    m = float(x.mean())
    if n < 2:
        return m, math.nan, math.nan, math.nan
    s = float(x.std(ddof=1))
    h = float(student.ppf(0.975, n - 1)) * s / math.sqrt(n)
    return m, s, m - h, m + h


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """Mean gain, std and Student-t 95 % CI per condition, design and metric.

    Conditions: ``all``; ``n_interferers = k``; ``elevated = yes/no`` (an interferer
    more than ``elevated_threshold_deg`` out of the horizontal plane).
    """
    conds = [("all", "all", np.ones(len(df), bool))]
    for k in sorted(df["n_interferers"].unique()):
        conds.append(("n_interferers", str(int(k)), (df["n_interferers"] == k).to_numpy()))
    for v in (False, True):
        conds.append(("elevated", "yes" if v else "no", (df["elevated"] == v).to_numpy()))
    recs = []
    for cond, value, mask in conds:
        if not mask.any():
            continue
        for col, dim, metric in _gain_columns(df):
            m, s, lo, hi = _ci(df.loc[mask, col].to_numpy())
            recs.append({"condition": cond, "value": value, "design": dim, "metric": metric,
                         "n": int(mask.sum()), "mean_gain_db": m, "std_db": s,
                         "ci95_low_db": lo, "ci95_high_db": hi})
    return pd.DataFrame.from_records(recs)


def summary_markdown(summary: pd.DataFrame, title: str) -> str:
    lines = [f"# {title}: gains over the input (mean, 95 % CI)", "",
             "| condition | value | design | metric | n | mean gain (dB) | 95 % CI (dB) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in summary.itertuples():
        ci = ("n/a" if not np.isfinite(r.ci95_low_db)
              else f"[{r.ci95_low_db:.2f}, {r.ci95_high_db:.2f}]")
        lines.append(f"| {r.condition} | {r.value} | {r.design} | {r.metric} | {r.n} | "
                     f"{r.mean_gain_db:.2f} | {ci} |")
    return "\n".join(lines) + "\n"


def plot_gains(df: pd.DataFrame, summary: pd.DataFrame, out_dir) -> list[Path]:
    """``gains.png`` (histograms per metric, designs overlaid) and
    ``gains_by_condition.png`` (mean and 95 % CI per condition)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    cols = _gain_columns(df)
    metrics = list(dict.fromkeys(m for _, _, m in cols))
    files = []
    fig, axes = plt.subplots(1, len(metrics), figsize=(5.5 * len(metrics), 3.8), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        for col, dim, m in cols:
            if m != metric:
                continue
            x = df[col].to_numpy(float)
            x = x[np.isfinite(x)]
            ax.hist(x, bins=min(40, max(5, len(x) // 4)), alpha=0.55,
                    label=f"{dim.upper()} RLSFI (mean {x.mean():.2f} dB)")
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlabel(f"{metric} gain over the input (dB)")
        ax.set_ylabel("trials")
        ax.legend(fontsize=8)
    fig.suptitle(f"Gain distributions, {len(df)} trials")
    fig.tight_layout()
    p = out_dir / "gains.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    files.append(p)

    sub = summary[summary["condition"] != "all"]
    fig, axes = plt.subplots(1, len(metrics), figsize=(5.5 * len(metrics), 3.8), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        s = sub[sub["metric"] == metric]
        labels = list(dict.fromkeys(f"{c}={v}" for c, v in zip(s["condition"], s["value"])))
        dims_ = list(dict.fromkeys(s["design"]))
        for j, dim in enumerate(dims_):
            sd = s[s["design"] == dim]
            xs = [labels.index(f"{c}={v}") + (j - (len(dims_) - 1) / 2) * 0.2
                  for c, v in zip(sd["condition"], sd["value"])]
            err = np.vstack([sd["mean_gain_db"] - sd["ci95_low_db"],
                             sd["ci95_high_db"] - sd["mean_gain_db"]])
            ax.errorbar(xs, sd["mean_gain_db"], yerr=np.nan_to_num(err), fmt="o", capsize=3,
                        label=f"{dim.upper()} RLSFI")
        ax.set_xticks(range(len(labels)), labels, rotation=30, fontsize=8)
        ax.set_ylabel(f"mean {metric} gain (dB), 95 % CI")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    p = out_dir / "gains_by_condition.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    files.append(p)
    return files


def write_outputs(df: pd.DataFrame, scenario, out_dir) -> tuple[list[Path], pd.DataFrame]:
    """trials.csv, summary.csv, summary.md and the two PNGs."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    p = out_dir / "trials.csv"
    df.to_csv(p, index=False)
    files.append(p)
    summary = summarize(df)
    p = out_dir / "summary.csv"
    summary.to_csv(p, index=False)
    files.append(p)
    p = out_dir / "summary.md"
    p.write_text(summary_markdown(summary, scenario.name))
    files.append(p)
    files += plot_gains(df, summary, out_dir)
    return files, summary


# =====================================================================================
# CLI
# =====================================================================================
def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m sim.batch",
        description="Monte-Carlo batch of random scenes on Dask (see sim/batch.py).")
    ap.add_argument("scenario", type=Path, help="scenario YAML with a 'montecarlo' section")
    ap.add_argument("--trials", type=int, default=None, help="number of trials (default: "
                    "montecarlo.trials)")
    ap.add_argument("--scheduler", default=None, help="address of a running Dask scheduler, "
                    "e.g. tcp://127.0.0.1:8786 (default: start a LocalCluster)")
    ap.add_argument("--workers", type=int, default=2, help="local worker processes, 1 thread "
                    "each (without --scheduler; default 2)")
    ap.add_argument("--out", type=Path, default=None, help="results directory (default "
                    "out/<scenario name>)")
    ap.add_argument("--resume", action="store_true", help="run only the trials missing from "
                    "the store in --out")
    ap.add_argument("--cache", type=Path, default=None, help="cache directory for the workers "
                    "(default: $HEADROOM_CACHE or ./.cache/headroom on each worker)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def main(argv=None) -> int:

    args = _parser().parse_args(argv)
    try:
        sc = load_scenario(args.scenario)
        if sc.montecarlo is None:
            raise ScenarioError([("montecarlo", "required field is missing (sim.batch needs "
                                  "a montecarlo section)")], str(args.scenario))
    except ScenarioError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    out = args.out if args.out is not None else Path("out") / sc.name
    try:
        res = run_batch(sc, out, trials=args.trials, scheduler=args.scheduler,
                        workers=args.workers, resume=args.resume,
                        progress=not args.no_progress, cache_dir=args.cache)
    except KeyboardInterrupt:
        print(f"\ninterrupted; every finished trial is in {out / STORE_NAME} -- rerun with "
              "--resume to run the rest", file=sys.stderr)
        return 130
    except (ValueError, NotImplementedError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    d = res.designs
    print(f"{len(res.ran)} trials run, {res.skipped} already stored, {len(res.failed)} failed; "
          f"{res.trial_rate:.3g} trials/s ({res.elapsed_s:.1f} s in all)")
    print(f"designs: {d['distinct']} distinct (look, design) pairs for this run, "
          f"{d['recomputed']} computed, {d['from_cache']} from the cache")
    if res.summary is not None:
        s = res.summary
        print(summary_markdown(s, sc.name))
    for f in res.files:
        print(f"wrote {f}")
    if res.failed:
        for i, err in sorted(res.failed.items())[:10]:
            print(f"trial {i} failed: {err}", file=sys.stderr)
        print(f"{len(res.failed)} trials failed; rerun with --resume", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
