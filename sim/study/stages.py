"""The stages of one study run (:func:`sim.study.engine.run_study`): the setup checked
before any work (:func:`study_setup`), the fixed designs, the RIRs of every source
position, the looks localised where the study steers from estimates, and one repetition
of the grid scored under every look of ``study.looks`` (per-scene designs, renders,
metrics, the target's DRR and C50, recognition)."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace

import pandas as pd

from sim.cache import Cache
from sim.evaluate.asr import (
    N_UTTERANCES,
    assign_utterances,
    check_study_transcripts,
    scene_asr,
    study_utterances,
)
from sim.evaluate.designs import TransferMemo, design_beamformers
from sim.evaluate.keys import direction_key, room_description
from sim.evaluate.looks import estimated_looks, steered_plan
from sim.evaluate.pipeline import PerScene, eval_inputs, per_scene_stage, score_plan
from sim.evaluate.plan import (
    StudyPlan,
    check_study_memory,
    dry_signals,
    repetition_plan,
    repetition_scenario,
    run_plan,
)
from sim.evaluate.rirs import apply_mismatch, source_rirs
from sim.evaluate.scene_designs import scene_methods, scene_noise_stds
from sim.evaluate.scenes import Channel, EvalInputs, channel_response, firs_of, plan_units
from sim.evaluate.scorer import response_measures
from sim.scenario import load_scenario
from sim.scenario.plugins import import_plugins
from sim.scene import build_head, build_room
from sim.signals.asr import direct_path_delay, recognise_utterances

__all__ = ["StudySetup", "study_setup", "fixed_designs", "study_rirs", "AsrSetup",
           "asr_stage", "Repetition", "repetition", "target_measures", "timed"]


@dataclass
class StudySetup:
    """A run's scenario, plan, cache, worker count and head, checked before any work."""

    scenario: object
    plan: StudyPlan
    cache: Cache
    workers: int
    head: object
    memo: TransferMemo


def study_setup(scenario, quick, cache, workers, scene_filter, duration_s) -> StudySetup:
    """The scenario (loaded, its plugins imported), plan, cache, worker count and head of
    a run, checked before any expensive work (transcripts, memory)."""
    if isinstance(scenario, (str, os.PathLike)):
        scenario = load_scenario(scenario)
    import_plugins(scenario.plugins)          # idempotent; the workers import them too
    if not isinstance(cache, Cache):
        cache = Cache(cache)
    workers = int(workers) if workers is not None else max(1, min(2, os.cpu_count() or 1))
    if workers < 1:
        raise ValueError(f"workers must be >= 1 (got {workers})")
    plan = run_plan(scenario, quick, duration_s, scene_filter, self_noise=True,
                    repetitions=True)
    if "asr" in plan.metrics:
        check_study_transcripts(plan)        # before any expensive work
    head = build_head(scenario)
    check_study_memory(plan, head.n_mics, workers,
                       "speech.quick_duration_s" if quick and duration_s is None
                       else "speech.duration_s")
    return StudySetup(scenario, plan, cache, workers, head, TransferMemo(head))


def fixed_designs(setup: StudySetup, plan: StudyPlan | None = None) -> dict:
    """``{(look key, method): DesignResult}`` of the methods not designed per scene
    (of ``plan``, default the setup's)."""
    plan = setup.plan if plan is None else plan
    looks = list({direction_key(s.look): s.look for s in plan.scenes}.values())
    per = set(scene_methods(plan.methods, plan.method_params))
    return design_beamformers(setup.head, looks, [m for m in plan.methods if m not in per],
                              fs=plan.fs, cache=setup.cache, length=plan.fir_length,
                              method_params=plan.method_params, transfer=setup.memo)


def study_rirs(setup: StudySetup) -> dict:
    """``{position key: (N, T)}`` of every source position, the mismatch folded in."""
    plan, head = setup.plan, setup.head
    room = build_room(setup.scenario, head)
    positions = [s.target_position for s in plan.scenes] + [
        p for s in plan.scenes for p in s.interferer_positions]
    rirs = source_rirs(room, positions, cache=setup.cache,
                       room_params=room_description(setup.scenario, head),
                       directivity=plan.source_directivity)
    return apply_mismatch(rirs, head.n_mics, plan.mismatch, plan.seed)


@dataclass
class AsrSetup:
    """Utterances per target, each scene's share (:func:`assign_utterances`) and the
    dry speech's scores per target ``{name: {utterance index: UtteranceScore}}``."""

    utterances: dict
    assignment: dict
    dry: dict

    def dry_values(self, scene) -> dict:
        """The scene's ``dry`` columns and per-utterance counts."""
        mine = self.assignment[scene.index]
        return scene_asr("dry", mine, [self.dry[scene.target][i] for i in mine])


def asr_stage(inputs: EvalInputs, plan: StudyPlan, per: PerScene, workers: int) -> AsrSetup:
    """Utterances of every target that end inside the signals under the largest
    direct-path delay of any (target, channel) unit, their assignment to the scenes,
    and the dry speech's scores (each assigned utterance recognised once)."""
    units = plan_units(plan.scenes, plan.methods, per.methods)
    delays = [direct_path_delay(channel_response(inputs, u.channel, u.target_position))
              for u in units]
    utts = study_utterances(plan, inputs.n, max(delays))
    assignment = assign_utterances(plan.scenes, {k: len(v) for k, v in utts.items()})
    dry = {}
    for name, u in utts.items():
        need = sorted({i for s in plan.scenes if s.target == name for i in assignment[s.index]})
        dry[name] = dict(zip(need, recognise_utterances(inputs.dry[name], plan.fs,
                                                        [u[i] for i in need],
                                                        workers=workers)))
    return AsrSetup(utts, assignment, dry)


@dataclass
class Repetition:
    """One repetition's plan (its seeds), inputs, per-scene stage, ASR setup and rows."""

    plan: StudyPlan
    inputs: EvalInputs
    per: PerScene
    asr: AsrSetup | None
    rows: dict
    designs: dict
    doa: pd.DataFrame | None = None


def timed(timings: dict, key: str, fn, *args):
    """``fn(*args)``, its seconds added to ``timings[key]``."""
    t0 = time.perf_counter()
    out = fn(*args)
    timings[key] = timings.get(key, 0.0) + time.perf_counter() - t0
    return out


def repetition(setup: StudySetup, r: int, executor, oracle: dict | None, timings: dict,
                bar) -> dict:
    """Repetition ``r`` of the grid under every look of the study (``study.looks``):
    ``{look: Repetition}``. Each repetition has its own seed's tail, speech and draws
    (:func:`sim.evaluate.plan.repetition_plan`); the oracle's designs do not depend on the
    seed, the estimated looks do (localised from this repetition's mixtures). Stage times
    add up over the repetitions."""
    plan = repetition_plan(setup.plan, r)
    rsetup = replace(setup, plan=plan, scenario=repetition_scenario(setup.scenario, r))
    rirs = timed(timings, "rirs_s", study_rirs, rsetup)
    dry = timed(timings, "speech_s", dry_signals, plan)
    looks, doa = timed(timings, "localisation_s", _estimated, rsetup, rirs, dry)
    out = {}
    for look in setup.scenario.study.looks:
        if look == "estimated":
            mplan = steered_plan(plan, looks)
            designs = timed(timings, "designs_s", fixed_designs, setup, mplan)
            out[look] = _scored(setup, mplan, rirs, dry, designs, executor, timings, bar,
                                None if doa is None else doa.assign(repetition=r))
        else:
            out[look] = _scored(setup, plan, rirs, dry, oracle, executor, timings, bar)
    return out


def _scored(setup: StudySetup, plan: StudyPlan, rirs: dict, dry: dict, designs: dict,
            executor, timings: dict, bar, doa: pd.DataFrame | None = None) -> Repetition:
    """One repetition's plan (one look) scored: per-scene designs, renders, metrics,
    the target's DRR and C50, ASR."""
    per = timed(timings, "scene_designs_s", per_scene_stage, setup.head, plan, rirs, dry,
                 setup.memo)
    t0 = time.perf_counter()
    inputs = eval_inputs(setup.head, plan, rirs, dry, firs_of(designs), per, executor)
    asr = None
    if "asr" in plan.metrics:
        asr = asr_stage(inputs, plan, per, setup.workers)
        inputs.asr_utterances, inputs.asr_assignment = asr.utterances, asr.assignment
    rows = score_plan(plan, inputs, per, executor, bar)
    for s in plan.scenes:
        rows[s.index].update(target_measures(inputs, plan, per, s.index))
        if asr is not None:
            rows[s.index] = {**asr.dry_values(s), **rows[s.index],
                             N_UTTERANCES: len(asr.assignment[s.index])}
    timings["evaluation_s"] = timings.get("evaluation_s", 0.0) + time.perf_counter() - t0
    return Repetition(plan, inputs, per, asr, rows, designs, doa)


def target_measures(inputs: EvalInputs, plan: StudyPlan, per: PerScene,
                    index: int) -> dict:
    """DRR and C50 (dB) of the scene's target through every channel:
    ``<channel>_drr_db``, ``<channel>_c50_db`` (:func:`sim.evaluate.scorer.response_measures`)."""
    scene = next(s for s in plan.scenes if s.index == index)
    out = {}
    for ch in ["input", *plan.methods]:
        fir = None if ch == "input" else (
            (index, ch) if ch in per.methods else (direction_key(scene.look), ch))
        resp = channel_response(inputs, Channel(ch, fir), scene.target_position)
        out[f"{ch}_drr_db"], out[f"{ch}_c50_db"] = response_measures(resp, plan.fs)
    return out


def _estimated(setup: StudySetup, rirs: dict, dry: dict) -> tuple:
    """``(looks, doa table)`` localised from the scenes' mixtures where the study steers
    from estimates (``study.looks``), else ``(None, None)``."""
    study, plan = setup.scenario.study, setup.plan
    if "estimated" not in study.looks:
        return None, None
    n = len(next(iter(dry.values())))
    return estimated_looks(plan, setup.head, rirs, dry, study,
                           setup.scenario.beamformer.sphere_grid_step_deg,
                           scene_noise_stds(plan, dry, rirs, n))
