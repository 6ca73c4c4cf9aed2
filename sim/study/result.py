"""What :func:`sim.study.engine.run_study` returns: :class:`StudyResult` (the scene
table, the designs and their curves, the plan, timings, run information, the listening
page's excerpts, the DOA errors and the per-utterance recognition)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import pandas as pd

from sim.evaluate.plan import StudyPlan
from sim.study.report import summary_table

__all__ = ["StudyResult"]


@dataclass
class StudyResult:
    """Result of :func:`run_study`.

    Attributes
    ----------
    scenes : DataFrame
        One row per scene: ``theta_int_deg, target_azimuth_deg, interferer_azimuth_deg,
        input_db, rlsfi_1d_db, rlsfi_2d_db, input_si_sdr_db, rlsfi_1d_si_sdr_db,
        rlsfi_2d_si_sdr_db`` (+ ``*_pesq``, ``*_stoi`` if asked for).
    designs : dict
        ``{(look_key, method): DesignResult}`` of the fixed designs.
    scene_designs : dict
        ``{(scene_index, method): DesignResult}`` of the per-scene designs
        (:mod:`sim.evaluate.scene_designs`: the oracle, the LCMV towards each interferer).
    design_curves : DataFrame
        WNG and DI per frequency of every design: ``freq_hz, method, look_azimuth_deg,
        look_theta_deg, wng_db, di_db``.
    plan : StudyPlan
    timings : dict
        Seconds per stage.
    info : dict
        Reference microphone, signal length, cache statistics, ...
    """

    scenes: pd.DataFrame
    designs: dict
    design_curves: pd.DataFrame
    plan: StudyPlan
    timings: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    files: list = field(default_factory=list)
    scene_designs: dict = field(default_factory=dict)
    #: excerpts for the listening page (:func:`sim.study.page.listening_audio`), or a
    #: function of no argument that makes them: the report calls it only after its
    #: tables and figures are written, so a failure there keeps them
    audio: dict | Callable = field(default_factory=dict)
    #: where the study has several looks: ``{look: audio}`` as ``audio``, each look's
    #: excerpts through its own designs
    look_audio: dict = field(default_factory=dict)
    #: per-scene DOA errors of the estimated looks (``study.looks`` with
    #: ``estimated``; :data:`sim.evaluate.looks.DOA_COLUMNS`), else None
    doa: pd.DataFrame | None = None
    #: with the metric ``asr``: the per-utterance scores
    #: (:func:`sim.evaluate.asr.utterance_table` with ``repetition`` first and, like
    #: ``scenes``, a ``look`` column where the study has several looks), else None
    asr_utterances: pd.DataFrame | None = None

    def summary(self) -> pd.DataFrame:
        """Per (theta_int, target azimuth) table (see :func:`sim.study.report.summary_table`;
        of the first look where the scenes have a ``look`` column)."""
        scenes = self.scenes
        if "look" in scenes:
            scenes = scenes[scenes.look == scenes.look.iloc[0]].drop(columns="look")
        return summary_table(scenes, self.plan.methods, self.plan.metrics)
