"""The two-speaker study engine (Barfuss, Buerger, Podschus & Kellermann, HSCMA 2017).

For each interferer polar angle ``theta_int`` (90 and 73.3 deg), each target azimuth and
each interferer azimuth (the grid of the scenario's ``study`` section), with the target
direction known:

* input fwSegSNR: reference = the target component at the frontmost microphone (the one
  nearest the facing direction +y of the head frame), processed = the mixture there;
* output fwSegSNR of every beamformer method of the scenario (``beamformer.methods``,
  by default the 1-D and the 2-D RLSFI designs) steered at the target: reference = the
  target component at the beamformer output, processed = the output;
* SI-SDR with the same reference/processed pairs (and PESQ / STOI if asked for);
* averaged over the interferer positions per target azimuth (:mod:`sim.study.report`).

``study.looks`` other than ``[oracle]``: the same run once per look, ``estimated``
with every scene's look localised from its mixture (:mod:`sim.evaluate.looks`),
reported side by side (:mod:`sim.study.looks_report`).

The engine never forms 12-channel mixtures (:mod:`sim.evaluate.scoring`):

1. RIRs are computed once per *distinct* source position (7 target + 12 interferer
   positions for the default grid), cached on disk (:mod:`sim.evaluate.rirs`).
2. One design per (look direction, method): 7 looks x 2 methods = 14
   (:mod:`sim.evaluate.designs`).
3. Each source reaches each channel through one effective response, one convolution
   of its dry signal per (source, channel).
4. The target component of a (target, channel) pair is the same for every interferer
   position, so its reference analysis is computed once per pair
   (:class:`sim.evaluate.scoring.TargetScorer`) and every mixture is scored against it.

The run's parts: :mod:`sim.study.stages` (setup, designs, RIRs, one repetition scored),
:mod:`sim.study.run_tables` (the scene table, design curves and run information from
the repetitions), :mod:`sim.study.result` (:class:`StudyResult`); this module runs them
in order and writes the report.
"""

from __future__ import annotations

import os
import time
from functools import partial

import pandas as pd

from sim.cache import Cache
from sim.evaluate.executor import Executor
from sim.evaluate.progress import progress_bar
from sim.study.looks_report import looks_table, write_looks_report
from sim.study.page import listening_audio
from sim.study.report import write_report
from sim.study.result import StudyResult
from sim.study.run_tables import (
    design_curves,
    repetitions_table,
    run_info,
    scene_table,
    utterances_table,
    write_speech_manifest,
)
from sim.study.stages import (
    AsrSetup,
    StudySetup,
    asr_stage,
    fixed_designs,
    repetition,
    study_rirs,
    study_setup,
    target_measures,
)

# the stages and tables are importable from here too, where run_study's callers look
__all__ = ["StudyResult", "run_study", "StudySetup", "study_setup", "fixed_designs",
           "study_rirs", "AsrSetup", "asr_stage", "target_measures", "scene_table",
           "design_curves", "write_speech_manifest"]


def run_study(scenario, quick: bool = False, out_dir=None, progress: bool = True,
              cache: Cache | str | os.PathLike | None = None, *, workers: int | None = None,
              scene_filter=None, duration_s: float | None = None,
              scheduler: str | None = None) -> StudyResult:
    """Run the two-speaker study of a scenario; write the report if ``out_dir`` is given.

    Parameters
    ----------
    scenario : Scenario or path
        A loaded :class:`sim.scenario.Scenario` (or a YAML path).
    quick : bool
        Speech of ``scenario.speech.quick_duration_s`` instead of ``duration_s``.
    out_dir : path, optional
        Write the report files there (:func:`sim.study.report.write_report`).
    progress : bool
        tqdm progress bar.
    cache : Cache, path or None
        Cache for designs, transfer matrices and RIRs (``None``: :class:`Cache()`, i.e.
        ``$HEADROOM_CACHE`` or ``./.cache/headroom``).
    workers : int, optional
        Worker processes for the metric evaluation (default ``min(2, os.cpu_count())``);
        1 runs everything in this process.
    scene_filter : callable, optional
        ``scene_filter(StudyScene) -> bool`` to run a subset of the grid.
    duration_s : float, optional
        Override the speech duration (seconds).
    scheduler : str, optional
        Address of a running Dask scheduler: the evaluation runs there
        (:class:`sim.evaluate.executor.Executor`).
    """
    t_start = time.perf_counter()
    timings: dict = {}
    setup = study_setup(scenario, quick, cache, workers, scene_filter, duration_s)
    plan = setup.plan
    executor = Executor(setup.workers, scheduler, plugins=setup.scenario.plugins)
    looks = setup.scenario.study.looks
    t0 = time.perf_counter()
    # the oracle's designs before the RIRs, as always: an interrupted run keeps both
    oracle = fixed_designs(setup) if "oracle" in looks else None
    timings["designs_s"] = time.perf_counter() - t0
    bar = progress_bar(plan.repetitions * len(looks) * sum(len(plan.methods) + 1
                                                           for _ in plan.scenes),
                       progress, f"{plan.name}: scenes x channels", unit="scene-channel")
    reps = []
    try:
        with executor:
            for r in range(plan.repetitions):
                reps.append(repetition(setup, r, executor, oracle, timings, bar))
    finally:
        bar.close()
    first = reps[0][looks[0]]
    designs, inputs, per, asr = first.designs, first.inputs, first.per, first.asr
    tables = {m: repetitions_table([rep[m] for rep in reps]) for m in looks}
    df = tables["oracle"] if looks == ["oracle"] else looks_table(tables)
    doa = None
    if "estimated" in looks and reps[0]["estimated"].doa is not None:
        doa = pd.concat([rep["estimated"].doa for rep in reps], ignore_index=True)
        doa.insert(0, "repetition", doa.pop("repetition"))
    curves = design_curves(designs, per.designs)
    timings["total_s"] = time.perf_counter() - t_start
    info = run_info(setup, inputs, len(designs) + len(per.designs), per, asr, quick)
    if asr is not None:            # distinct utterances: new ones in every repetition
        info["asr_utterances_per_signal"] = {
            k: sum(len(rep[looks[0]].asr.utterances[k]) for rep in reps)
            for k in asr.utterances}
    result = StudyResult(scenes=df, designs=designs, design_curves=curves, plan=plan,
                         timings=timings, info=info, scene_designs=per.designs, doa=doa,
                         asr_utterances=utterances_table(reps, looks))
    if out_dir is not None:
        # every look's excerpts through its own plan (its looks) and its own filters; made
        # lazily, after the tables (an estimated-only study has no oracle looks)
        result.look_audio = {m: partial(listening_audio, reps[0][m].plan.scenes,
                                        plan.methods, reps[0][m].inputs,
                                        reps[0][m].per.methods) for m in looks}
        result.audio = result.look_audio[looks[0]]
        t0 = time.perf_counter()
        result.files = write_report(result, out_dir) if looks == ["oracle"] else \
            write_looks_report(result, out_dir)
        result.files.append(write_speech_manifest(plan, out_dir))
        timings["report_s"] = time.perf_counter() - t0
        timings["total_s"] = time.perf_counter() - t_start
    return result
