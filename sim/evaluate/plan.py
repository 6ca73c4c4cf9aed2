"""What a study run reads from its scenario: the scenes, the sources' dry signals,
the beamformer methods and the metrics (:func:`study_plan`), and the column names
every runner shares."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import numpy as np
import pandas as pd

from sim.checks import check_memory
from sim.evaluate.keys import position_key
from sim.geometry import Directions
from sim.metrics import METRICS
from sim.scenario import derive_seed
from sim.scene import speech_seed
from sim.signals.mix import level
from sim.signals.speech import speech_signal
from sim.signals.speech_draw import (
    draw_speech,
    manifest_table,
    seeded_speech,
    speech_from_spans,
)

__all__ = ["DEFAULT_METRICS", "StudyScene", "StudyPlan", "column",
           "repetition_seed", "repetition_plan", "repetition_scenario",
           "study_repetitions", "with_repetitions",
           "split_column", "study_plan", "run_plan", "dry_signals", "speech_manifest",
           "plan_manifest",
           "check_study_memory", "mic_render_bytes", "sphere_grid_size"]

#: Metrics computed unless the scenario asks otherwise (every metric, these and any
#: other of :data:`sim.metrics.METRICS`, is scored through its registry entry).
DEFAULT_METRICS = ("fwsegsnr", "si_sdr")
#: Bytes the reference microphone's renders of a run may take (float64, one per distinct
#: source position); beyond it each unit renders its own, as for the other channels.
MIC_RENDER_BUDGET_BYTES = 2 * 2 ** 30


def column(channel: str, metric: str) -> str:
    """Column name of a channel's metric (:meth:`sim.metrics.Metric.column`):
    ``input_db``, ``rlsfi_2d_si_sdr_db``, ...

    A channel is ``"input"`` (the frontmost microphone) or a beamformer method name.
    """
    return METRICS[metric].column(channel)


def split_column(name: str) -> tuple[str | None, str | None]:
    """The inverse of :func:`column`: ``"rlsfi_2d_si_sdr_db"`` -> ``("rlsfi_2d",
    "si_sdr_db")``; ``(None, None)`` for a name that is no metric column."""
    for suffix in sorted((m.suffix for m in METRICS.values()), key=len, reverse=True):
        if name.endswith("_" + suffix) and len(name) > len(suffix) + 1:
            return name[:-len(suffix) - 1], suffix
    return None, None


@dataclass
class StudyScene:
    """One scene of the study grid, in the form the engine needs."""

    index: int
    theta_int_deg: float
    target_azimuth_deg: float
    interferer_azimuth_deg: float
    target: str                          # source name of the target
    target_position: tuple               # position key
    interferers: tuple                   # ((source name, position key), ...)
    look: Directions                     # target direction, head frame
    #: every interferer's (azimuth_deg, theta_deg) in the head frame (LCMV nulls);
    #: empty: the study grid's one interferer at (interferer_azimuth_deg, theta_int_deg)
    interferer_directions_deg: tuple = ()

    @property
    def null_directions_deg(self) -> list:
        """The interferers' head-frame directions (deg), nulls of a per-scene LCMV."""
        return [tuple(d) for d in self.interferer_directions_deg] or [
            (self.interferer_azimuth_deg, self.theta_int_deg)]

    @property
    def interferer_positions(self) -> tuple:
        return tuple(p for _, p in self.interferers)


@dataclass
class StudyPlan:
    """Everything :func:`run_study` reads from a scenario (see :func:`study_plan`)."""

    name: str
    fs: int
    seed: int
    scenes: list
    speech: dict                 # source name -> speech spec
    speech_seeds: dict           # source name -> seed (sim.scene.speech_seed)
    levels_db: dict              # source name -> level at the source, dB re unit power
    duration_s: float
    methods: tuple               # beamformer method names (beamforming.METHODS), in order
    method_params: dict          # method name -> its parameters (design_weights keywords)
    fir_length: int
    metrics: tuple
    mismatch: Any = None
    self_noise_snr_db: float | None = None
    source_directivity: Any = "omni"     # pattern name or DirectivitySpec, facing the head
    repetitions: int = 1                 # independent runs of the grid, one seed each
    repetition: int = 0                  # which of them this plan is
    reference: str = "image"             # the metrics' reference: "image" or "direct"
    reference_early_s: float = 0.05      # "direct": early part kept after the direct sound, s
    roles: dict = field(default_factory=dict)    # source name -> "target" | "interferer"
    #: ``speech.voices``: the pool each repetition draws its voices from (sim.signals.speech_draw)
    voice_pool: tuple = ()
    #: this repetition's drawn speech, {name: SourceSpeech} (repetition_plan; pool only)
    source_speech: dict | None = None
    #: the scenario's ``noise:`` entries (sim.scenario.noise.NoiseFieldConfig), diffuse
    #: fields added to every scene as interference (sim.evaluate.noise_fields)
    noise_fields: tuple = ()


def study_plan(scenario, quick: bool = False) -> StudyPlan:
    """Read the study from a :class:`sim.scenario.Scenario` (it needs a ``study`` section).

    Levels, seeds and speech follow :func:`sim.scene.simulate_scene` / :func:`sim.signals.mix.mix`
    exactly: unit mean power per dry signal times ``10 ** (level_db / 20)``, speech
    seed ``speech_seed(scenario, source name)``.
    """

    if getattr(scenario, "study", None) is None:
        raise ValueError(f"scenario {scenario.name!r} has no 'study' section; run_study "
                         "needs the study grid (use sim.render for single scenes)")
    speech, seeds, levels, roles = {}, {}, {}, {}
    scenes = []
    for sc in scenario.scenes():
        targets, interferers = sc.targets, sc.interferers
        if len(targets) != 1:
            raise ValueError(f"scene {sc.label!r}: the study needs exactly one target")
        for src in sc.sources:
            for table, value in ((speech, src.speech), (levels, float(src.level_db))):
                if table.setdefault(src.name, value) != value:
                    raise ValueError(f"source {src.name!r} changes its speech/level between "
                                     "scenes; the study engine needs one dry signal per name")
            seeds[src.name] = speech_seed(scenario, src.name)
            roles[src.name] = src.role
        t = targets[0]
        extra = len(interferers) > 1         # fixed 'sources' beside the grid's interferer
        scenes.append(StudyScene(
            index=sc.index, theta_int_deg=float(sc.interferer_theta_deg),
            target_azimuth_deg=float(sc.target_azimuth_deg),
            interferer_azimuth_deg=float(sc.interferer_azimuth_deg),
            target=t.name, target_position=position_key(t.position_m),
            interferers=tuple((i.name, position_key(i.position_m)) for i in interferers),
            look=t.direction,
            interferer_directions_deg=tuple((float(i.azimuth_deg), float(i.theta_deg))
                                            for i in interferers) if extra else ()))
    bf = scenario.beamformer
    metrics = tuple(scenario.metrics)
    for req in reversed(DEFAULT_METRICS):        # the study always reports these two
        if req not in metrics:
            metrics = (req,) + metrics
    return StudyPlan(
        name=scenario.name, fs=int(scenario.fs), seed=int(scenario.seed), scenes=scenes,
        speech=speech, speech_seeds=seeds, levels_db=levels,
        duration_s=float(scenario.speech.quick_duration_s if quick
                         else scenario.speech.duration_s),
        methods=bf.names, method_params=bf.method_params(), fir_length=int(bf.fir_length),
        metrics=metrics,
        mismatch=scenario.head.mismatch, self_noise_snr_db=scenario.head.self_noise_snr_db,
        source_directivity=_directivity(scenario.study.directivity_spec),
        repetitions=study_repetitions(scenario, quick), reference=scenario.study.reference,
        reference_early_s=float(scenario.study.reference_early_s), roles=roles,
        voice_pool=tuple(getattr(scenario.speech, "voices", ()) or ()),
        noise_fields=tuple(getattr(scenario, "noise", ()) or ()))


def study_repetitions(scenario, quick: bool = False) -> int:
    """Repetitions of a run: ``study.quick_repetitions`` for a quick run where it is
    given, else ``study.repetitions``."""
    study = scenario.study
    q = getattr(study, "quick_repetitions", None)
    return int(q if quick and q is not None else study.repetitions)


def with_repetitions(scenario, repetitions: int):
    """The scenario with ``repetitions`` repetitions for quick and full runs alike
    (``study.repetitions`` replaced, ``study.quick_repetitions`` cleared): what an
    override such as ``sim.run --repetitions`` means."""
    study = scenario.study.model_copy(update={"repetitions": int(repetitions),
                                              "quick_repetitions": None})
    return scenario.model_copy(update={"study": study})


def repetition_seed(seed: int, repetition: int) -> int:
    """The scenario seed of a repetition: the seed itself for the first (so one
    repetition is the run of before), ``derive_seed(seed, "repetition", r)`` after."""
    return int(seed) if repetition == 0 else derive_seed(int(seed), "repetition", repetition)


def repetition_scenario(scenario, repetition: int):
    """The scenario with its seed replaced by :func:`repetition_seed` (the room's tail,
    the speech and every draw follow it)."""
    return scenario.model_copy(update={"seed": repetition_seed(scenario.seed, repetition)})


def repetition_plan(plan: StudyPlan, repetition: int) -> StudyPlan:
    """The plan of one repetition: its seed and its sources' speech seeds (as
    :func:`sim.scene.speech_seed` derives them from the repetition's seed)."""
    seed = repetition_seed(plan.seed, repetition)
    seeds = {name: derive_seed(seed, "speech", name) for name in plan.speech_seeds}
    out = replace(plan, seed=seed, speech_seeds=seeds, repetition=int(repetition))
    if plan.voice_pool:
        drawn = _pool_draw(plan.voice_pool, tuple(plan.speech), int(plan.repetitions),
                           int(plan.seed), int(plan.fs), float(plan.duration_s))[repetition]
        out.source_speech = drawn
        out.speech = {name: sp.spec for name, sp in drawn.items()}
    return out


@lru_cache(maxsize=8)
def _pool_draw(pool: tuple, names: tuple, repetitions: int, seed: int, fs: int,
               duration_s: float) -> list:
    """:func:`sim.signals.speech_draw.draw_speech` for a study's pool (once per run)."""
    return draw_speech(pool, names, repetitions, seed, fs, duration_s)


def plan_manifest(plan: StudyPlan) -> pd.DataFrame:
    """The ``speech_manifest.csv`` rows of what :func:`dry_signals` renders for ``plan``.

    One repetition, ``plan.repetition`` (column ``repetition``): the drawn speech of a
    voice pool (``plan.source_speech``, :func:`repetition_plan`), else each source's
    spec in the order of its speech seed (:func:`sim.signals.speech.speech_signal`).
    Computed from the plan alone (no rendering). Columns
    :data:`sim.signals.speech_draw.MANIFEST_COLUMNS`.
    """
    rep = plan.source_speech if plan.source_speech is not None else {
        name: seeded_speech(spec, plan.fs, plan.duration_s, plan.speech_seeds[name])
        for name, spec in plan.speech.items()}
    return manifest_table([rep], plan.roles, plan.fs).assign(repetition=int(plan.repetition))


def speech_manifest(plan: StudyPlan) -> pd.DataFrame:
    """``speech_manifest.csv`` of a run: who says what, where, in every repetition.

    Computed from the plan alone (no rendering): :func:`plan_manifest` of every
    repetition's plan (:func:`repetition_plan`): with a voice pool the study's draw
    (:func:`sim.signals.speech_draw.draw_speech`), else each source's spec in the order of its
    repetition's speech seed (:func:`sim.signals.speech.speech_signal`). Columns
    :data:`sim.signals.speech_draw.MANIFEST_COLUMNS`.
    """
    return pd.concat([plan_manifest(repetition_plan(plan, r))
                      for r in range(plan.repetitions)], ignore_index=True)


def dry_signals(plan: StudyPlan) -> dict[str, np.ndarray]:
    """The dry signal of every source name, levelled as :func:`sim.signals.mix.mix` does
    (unit mean power, then ``10 ** (level_db / 20)``), cut to a common length."""

    out = {}
    for name, spec in plan.speech.items():
        if plan.source_speech is not None:
            x = speech_from_spans(plan.source_speech[name], plan.fs)
        else:
            x = speech_signal(spec, plan.fs, plan.duration_s, seed=plan.speech_seeds[name])
        out[name] = level(x, plan.levels_db[name], name)
    n = min(len(x) for x in out.values())
    return {k: v[:n] for k, v in out.items()}


def run_plan(scenario, quick: bool = False, duration_s: float | None = None,
             scene_filter=None, *, self_noise: bool = False,
             repetitions: bool = False) -> StudyPlan:
    """:func:`study_plan` as a run uses it: the speech duration overridden, the scenes
    filtered (``scene_filter(StudyScene) -> bool``), and an empty grid refused, as is
    sensor self-noise unless the engine adds it (``self_noise``: the still study does,
    :mod:`sim.signals.selfnoise`), and ``study.repetitions`` > 1 or ``study.reference: direct``
    unless the engine runs them (``repetitions``: the still study does)."""
    plan = study_plan(scenario, quick=quick)
    if not repetitions and (plan.repetitions > 1 or plan.reference != "image"):
        raise NotImplementedError(
            "study.repetitions / study.reference: this engine runs one repetition against "
            "the image reference (the still study runs more); set repetitions: 1 and "
            "reference: image")
    if plan.self_noise_snr_db is not None and not self_noise:
        raise NotImplementedError(
            "head.self_noise_snr_db: sensor self-noise is not supported by this engine "
            "(the still study supports it); set it to null")
    if duration_s is not None:
        plan.duration_s = float(duration_s)
    if scene_filter is not None:
        plan.scenes = [s for s in plan.scenes if scene_filter(s)]
    if not plan.scenes:
        raise ValueError("the scenario defines no scene (or the filter removed them all)")
    return plan


def _directivity(spec):
    """A first-order pattern by its name (the RIR cache key of before), else the spec."""
    return spec.pattern if spec.is_first_order else spec


def sphere_grid_size(step_deg: float) -> int:
    """Directions of ``sphere_grid(step_deg)`` (both poles once, 360/step per ring),
    without building it."""
    rings = int(round(180.0 / step_deg)) - 1
    return rings * int(round(360.0 / step_deg)) + 2


def mic_render_bytes(n_samples: int, n_sources: int) -> int:
    """Memory the reference microphone's renders of a run take (0 beyond the budget
    :data:`MIC_RENDER_BUDGET_BYTES`, where each unit renders its own)."""
    size = 8 * int(n_samples) * int(n_sources)
    return size if size <= MIC_RENDER_BUDGET_BYTES else 0


def check_study_memory(plan: StudyPlan, n_mics: int, workers: int,
                       duration_field: str = "speech.duration_s") -> None:
    """Refuse a plan whose largest allocations exceed the available memory, naming the
    scenario setting that sizes them (before any design or RIR is computed).

    The largest are the head transfer matrix of the finest design grid, complex
    (L/2 + 1, M, N) with its diffuse-field matrix, and the speech: every dry signal,
    the renders at the reference microphone (one per distinct source position,
    :func:`mic_render_bytes`) and about six signal-length buffers
    per worker process (renders, convolutions).
    """
    steps = [p["grid_step_deg"] for p in plan.method_params.values() if "grid_step_deg" in p]
    if steps:
        F, M = plan.fir_length // 2 + 1, sphere_grid_size(min(steps))
        check_memory(2 * F * M * n_mics * 16,
                     f"the design grid's transfer matrix ({F} frequencies x {M} directions "
                     f"x {n_mics} microphones; beamformer.fir_length = {plan.fir_length}, "
                     f"grid_step_deg = {min(steps):g})",
                     "pass a smaller beamformer.fir_length or a larger grid_step_deg")
    n = plan.duration_s * plan.fs
    sources = {src for s in plan.scenes for src in [(s.target, s.target_position),
                                                     *s.interferers]}
    fields = 8 * n * n_mics * (1 + workers) if plan.noise_fields else 0   # the field, outputs
    check_memory(8 * n * (len(plan.speech) + 6 * workers) + mic_render_bytes(n, len(sources))
                 + fields,
                 f"{plan.duration_s:g} s of speech per source at {plan.fs} Hz "
                 f"({duration_field})", f"pass a shorter {duration_field}")
