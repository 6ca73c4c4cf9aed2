"""Run the robustness sweep of a scenario on the one executor and report it.

``python -m sim.robustness scenarios/robustness.yaml --out DIR [--quick] [--workers 2]``
runs one :func:`sim.robustness.tasks.level_task` per (perturbation level, draw) on
:class:`sim.evaluate.executor.Executor` (``--workers`` local processes, or
``--scheduler``), commits each finished unit to the batch's durable store
(:mod:`sim.batch.store`, ``DIR/results.sqlite``: a Ctrl-C keeps every finished unit,
``--resume`` runs only the missing ones, never one twice) and writes the report of
:mod:`sim.robustness.report`.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from sim.batch.store import ResultStore, damaged_notice, open_store
from sim.evaluate.executor import Executor
from sim.evaluate.plan import plan_manifest, study_plan
from sim.robustness.tasks import SweepWork, sweep_unit
from sim.scenario.plugins import import_plugins

__all__ = ["run_robustness", "sweep_units", "write_manifest"]


def sweep_units(cfg) -> list[tuple[int, int]]:
    """``(level index, draw)`` of every unit; a level without any random perturbation
    gives the same rows in every draw, so it has one."""
    return [(li, k) for li, lv in enumerate(cfg.levels)
            for k in range(cfg.draws if lv.random else 1)]


def _open(out_dir, scenario, cfg, quick, resume) -> ResultStore:
    extra = {"robustness": cfg.model_dump(mode="json"), "quick": bool(quick)}
    store = open_store(out_dir, scenario, resume=resume, extra=extra)   # before any work
    if store.dropped:                  # damaged units: named, and only they run again
        print(f"sim.robustness: {damaged_notice(store)}", file=sys.stderr)
    return store


def write_manifest(scenario, out_dir, quick: bool) -> Path:
    """``<out_dir>/speech_manifest.csv``: the speech every unit renders (each level and
    draw speaks the same: :func:`sim.robustness.tasks.level_task`'s plan), from the
    plan alone (:func:`sim.evaluate.plan.plan_manifest`); returns its path."""
    p = Path(out_dir) / "speech_manifest.csv"
    plan_manifest(study_plan(scenario, quick=quick)).to_csv(p, index=False,
                                                           float_format="%.6f")
    return p


def run_robustness(scenario, cfg, out_dir=None, *, quick: bool = True, workers: int = 2,
                   scheduler: str | None = None, cache_dir=None, progress: bool = True,
                   resume: bool = False,
                   on_stored: Callable[[int, list], None] | None = None) -> pd.DataFrame:
    """The sweep's rows as a DataFrame (see :func:`level_task`); report in ``out_dir``.

    Parameters
    ----------
    scenario : Scenario
        With a ``study`` grid (the scenes) and the swept methods.
    cfg : RobustnessConfig
    out_dir : path, optional
        The store ``results.sqlite``, ``speech_manifest.csv`` (written before the
        work) and the report (``robustness.csv``, ``robustness_summary.csv``,
        ``robustness.md``, the figures); without it the units are kept in memory only.
    quick : bool
        Quick speech (``speech.quick_duration_s``).
    workers : int
        Local worker processes; 0 or 1 runs every unit in this process.
    scheduler : str, optional
        Address of a running Dask scheduler instead of local processes.
    resume : bool
        Run only the units missing from the store of ``out_dir``.
    on_stored : callable, optional
        ``on_stored(unit id, rows)`` after a unit is committed (tests, monitoring).
    """
    t0 = time.perf_counter()
    import_plugins(scenario.plugins)
    units = sweep_units(cfg)
    ex = Executor(workers, scheduler, plugins=scenario.plugins)   # a bad scheduler: seconds
    store = None if out_dir is None else _open(out_dir, scenario, cfg, quick, resume)
    if out_dir is not None:
        write_manifest(scenario, out_dir, quick)
    done = {} if store is None else {r["trial"]: r["metrics"]["rows"] for r in store.rows()}
    todo = [k for k in range(len(units)) if k not in done]
    work = SweepWork(scenario, cfg, quick, None if cache_dir is None
                     else str(Path(cache_dir).resolve()))
    try:
        with ex:
            for out in ex.map(sweep_unit, work, [units[k] for k in todo]):
                if out.error is not None:
                    raise out.error
                k = todo[out.index]
                li, draw = units[k]
                if store is not None:
                    store.add({"trial": k, "params": {"level": cfg.levels[li].name,
                                                      "draw": draw},
                               "metrics": {"rows": out.value}, "info": {}})
                done[k] = out.value
                if on_stored is not None:
                    on_stored(k, out.value)
                if progress:
                    print(f"  level {cfg.levels[li].name}, draw {draw}: done", flush=True)
    finally:
        if store is not None:
            store.close()
    order = {lv.name: i for i, lv in enumerate(cfg.levels)}
    df = pd.DataFrame.from_records([r for k in sorted(done) for r in done[k]])
    df = df.sort_values(["level", "draw", "scene", "method", "wng_db"],
                        key=lambda c: c.map(order) if c.name == "level" else c,
                        kind="stable").reset_index(drop=True)
    if out_dir is not None:
        from sim.robustness.report import write_robustness_report

        write_robustness_report(df, cfg, out_dir, elapsed_s=time.perf_counter() - t0,
                                scenario=scenario, quick=quick)
    return df
