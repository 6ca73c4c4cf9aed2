"""The batch client: :func:`run_batch` draws the trials, runs the designs and the trials
on the one executor (:class:`sim.evaluate.executor.Executor`: local processes, Dask with
a scheduler, or this process) and commits each finished trial to the store."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import pandas as pd

from sim.batch.draws import look_of, montecarlo_of, trial_params
from sim.batch.store import ResultStore, damaged_notice, open_store
from sim.batch.summary import check_trial_row, load_results, write_outputs
from sim.batch.tasks import BatchWork, design_task, trial_task, trials_manifest
from sim.evaluate.executor import Executor
from sim.evaluate.progress import progress_bar
from sim.evaluate.scene_designs import scene_methods
from sim.scenario import load_scenario
from sim.scenario.plugins import import_plugins

__all__ = ["BatchResult", "run_batch"]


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
    dropped: dict = field(default_factory=dict)   # damaged stored rows run again: why
    wanted: list = field(default_factory=list)    # the trials this run is about
    stored_total: int = 0                         # rows in the store, all trials
    missing: list = field(default_factory=list)   # wanted trials not in the store


@dataclass
class BatchSetup:
    """A batch run's checked inputs: the trials to run and the open store."""

    scenario: object
    out_dir: Path
    n_trials: int
    store: ResultStore
    run_id: int
    todo: list
    skipped: int
    wanted: list
    fixed_methods: list


def _setup(scenario, out_dir, trials, workers, resume, only, client, scheduler,
           notice=None) -> BatchSetup:
    import_plugins(scenario.plugins)
    mc = montecarlo_of(scenario)
    if "asr" in scenario.metrics:
        raise ValueError("metrics: asr is scored by the study (python -m sim.run), not by "
                         "sim.batch; leave it out of the batch's metrics")
    n_trials = int(trials if trials is not None else mc.trials)
    if n_trials < 1:
        raise ValueError(f"--trials must be >= 1 (got {n_trials})")
    if client is None and scheduler is None and int(workers) < 0:
        raise ValueError(f"workers must be >= 0 (0: in this process; got {workers})")
    out_dir = Path(out_dir)
    store = open_store(out_dir, scenario, resume=resume,    # checked before any work
                       check_row=check_trial_row)
    if store.dropped and notice is not None:
        notice(damaged_notice(store))
    run_id = int(store.meta("runs", 0)) + 1
    store.set_meta("runs", run_id)
    store.set_meta("n_trials", max(n_trials, int(store.meta("n_trials", 0) or 0)))
    done = store.trials()
    wanted = list(range(n_trials)) if only is None else sorted(
        set(int(i) for i in only) & set(range(n_trials)))
    per = scene_methods(scenario.beamformer.names, scenario.beamformer.method_params())
    return BatchSetup(scenario, out_dir, n_trials, store, run_id,
                      todo=[i for i in wanted if i not in done],
                      skipped=len([i for i in wanted if i in done]), wanted=wanted,
                      fixed_methods=[m for m in scenario.beamformer.names if m not in per])


@dataclass
class DesignStage:
    """The fixed designs' FIR filters ``{(look_deg, method): (N, L)}``, the looks whose
    design failed (look -> error) and the counts of :attr:`BatchResult.designs`."""

    firs: dict
    failed: dict
    stats: dict


def _designs(ex: Executor, setup: BatchSetup, work: BatchWork) -> DesignStage:
    looks = sorted({look_of(trial_params(setup.scenario, i)) for i in setup.todo})
    items = [(lk, m) for lk in looks for m in setup.fixed_methods]
    stats = {"distinct": len(items), "recomputed": 0, "from_cache": 0}
    firs, failed = {}, {}
    for out in ex.map(design_task, work, items, retries=1):
        lk, m = items[out.index]
        if out.error is not None:     # a design that fails makes its trials fail
            failed[lk] = f"design {m} at {lk}: {type(out.error).__name__}: {out.error}"
            continue
        setup.store.add_design(setup.run_id, out.value)
        stats["recomputed" if out.value["recomputed"] else "from_cache"] += 1
        firs[(lk, m)] = out.value["fir"]
    return DesignStage(firs, failed, stats)


def _trials(ex: Executor, setup: BatchSetup, work: BatchWork, designs: DesignStage,
            resubmits: int, stored: Callable[[dict], None]) -> dict:
    """Run the trials whose designs exist; returns ``{trial: error}`` of the failed."""
    failed = {}
    todo = []
    for i in setup.todo:
        lk = look_of(trial_params(setup.scenario, i))
        if lk in designs.failed:
            failed[i] = designs.failed[lk]
        else:
            todo.append(i)
    for out in ex.map(trial_task, work, todo, retries=resubmits):
        if out.error is not None:
            failed[todo[out.index]] = f"{type(out.error).__name__}: {out.error}"
        else:
            stored(out.value)
    return failed


def run_batch(scenario, out_dir, *, trials: int | None = None, scheduler: str | None = None,
              workers: int = 2, resume: bool = False, progress: bool = True,
              cache_dir=None, cache_rirs: bool = True, client=None, resubmits: int = 2,
              on_stored: Callable[[int, dict], None] | None = None,
              write_report: bool = True, only: Iterable[int] | None = None,
              notice: Callable[[str], None] | None = None) -> BatchResult:
    """Run (or resume) a Monte-Carlo batch; see the module docstring of :mod:`sim.batch`.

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
        Local worker processes when no scheduler/client is given; 0 or 1 runs in this
        process.
    resume : bool
        Run only the trials missing from the store.
    cache_dir : path, optional
        Cache directory handed to the workers (default: each worker's
        ``$HEADROOM_CACHE`` or ``./.cache/headroom``).
    cache_rirs : bool
        Cache RIRs (designs are always cached).
    client : distributed.Client, optional
        Use this client (not closed here).
    resubmits : int
        Times a failed trial (a worker lost, an exception) is run again.
    on_stored : callable, optional
        ``on_stored(trial, row)`` after a trial is committed (tests, monitoring).
    only : iterable of int, optional
        Restrict the run to these trial indices (within ``range(trials)``).
    notice : callable, optional
        ``notice(line)`` for what the user must know before the work starts (damaged
        stored rows, which are run again).

    Notes
    -----
    The table and the summary cover the wanted trials only (``range(trials)``, or
    ``only``), also when the store holds more (``stored_total``); the wanted trials not
    in the store at the end (failed) are ``missing``, and the summary says so at its top.
    """
    t_start = time.perf_counter()
    if isinstance(scenario, (str, os.PathLike)):
        scenario = load_scenario(scenario)
    ex = Executor(workers, scheduler, client=client, plugins=scenario.plugins)  # seconds
    setup = _setup(scenario, out_dir, trials, workers, resume, only, client, scheduler,
                   notice)
    work = BatchWork(setup.scenario, None if cache_dir is None
                     else str(Path(cache_dir).resolve()), cache_rirs)
    bar = progress_bar(len(setup.wanted), progress and bool(setup.todo),
                       f"{setup.scenario.name}", initial=setup.skipped, unit="trial")
    ran: list[int] = []

    def stored(row):
        if setup.store.add(row):
            ran.append(int(row["trial"]))
            bar.update(1)
            if on_stored is not None:
                on_stored(int(row["trial"]), row)

    designs = DesignStage({}, {}, {"distinct": 0, "recomputed": 0, "from_cache": 0})
    failed: dict = {}
    t_designs = time.perf_counter()
    try:
        with ex:
            if setup.todo:
                designs = _designs(ex, setup, work)
                t_designs = time.perf_counter()
                work = BatchWork(work.scenario, work.cache_dir, work.cache_rirs, designs.firs)
                failed = _trials(ex, setup, work, designs, resubmits, stored)
    finally:
        bar.close()
    t_run = max(time.perf_counter() - t_designs, 1e-9)
    result = BatchResult(out_dir=setup.out_dir, n_trials=setup.n_trials, ran=ran,
                         skipped=setup.skipped, failed=failed, designs=designs.stats,
                         elapsed_s=time.perf_counter() - t_start,
                         trial_rate=len(ran) / t_run if ran else 0.0,
                         dropped=dict(setup.store.dropped), wanted=list(setup.wanted))
    try:
        table = load_results(setup.store)
        result.stored_total = len(table)
        if len(table):
            table = table[table["trial"].isin(setup.wanted)].reset_index(drop=True)
        result.missing = sorted(set(setup.wanted) - set(table["trial"] if len(table) else ()))
        result.table = table
        if write_report and len(table):
            result.files, result.summary = write_outputs(
                table, setup.scenario, setup.out_dir, wanted=setup.wanted,
                stored_total=result.stored_total)
            p = setup.out_dir / "speech_manifest.csv"
            trials_manifest(setup.scenario, table["trial"]).to_csv(
                p, index=False, float_format="%.6f")
            result.files.append(p)
    finally:
        setup.store.close()
    return result
