"""The :class:`Scenario` model: every section, and the checks across sections."""

from __future__ import annotations

from pydantic import Field, PrivateAttr, ValidationInfo, field_validator, model_validator

from sim.extras import metric_problem
from sim.limits import MIN_FS_HZ
from sim.metrics.registry import METRICS, RESERVED, is_builtin, probe_metric
from sim.scenario.checks import montecarlo_problems, scene_problems
from sim.scenario.errors import Problems, ScenarioError, short
from sim.scenario.fields import Section, base_dir, sofa_sampling_rate, transcript_problem
from sim.scenario.generator_checks import (
    SceneGeneratorConfig,
    generated_problems,
    generator_problems,
)
from sim.scenario.generators import SCENE_GENERATORS, default_generator
from sim.scenario.head import HeadConfig
from sim.scenario.localization import LocalizationConfig
from sim.scenario.localization_checks import localization_problems, look_problems
from sim.scenario.montecarlo import MonteCarloConfig
from sim.scenario.motion import MotionConfig, motion_problems
from sim.scenario.noise import NoiseFieldConfig
from sim.scenario.plugins import import_plugins, resolve_plugin
from sim.scenario.robustness import RobustnessConfig
from sim.scenario.scenes import SceneSpec, expand_scenes
from sim.scenario.sections import RoomConfig, SourceConfig, SpeechConfig
from sim.scenario.study import BeamformerConfig, StudyConfig

__all__ = ["Scenario"]


class Scenario(Section):
    """A complete scenario; see ``scenarios/README.md`` for every field."""

    name: str = Field(min_length=1)
    fs: int = Field(16000, ge=MIN_FS_HZ, le=384000)
    seed: int = Field(0, ge=0)
    # before every field that names a method or a metric: validated (imported) first
    plugins: tuple[str, ...] = ()
    #: the scene generator (sim.scenario.generators); None: grid / montecarlo / sources
    scene_generator: SceneGeneratorConfig | None = None
    room: RoomConfig
    head: HeadConfig
    sources: list[SourceConfig] = Field(default_factory=list)
    noise: list[NoiseFieldConfig] = Field(default_factory=list)
    speech: SpeechConfig = Field(default_factory=SpeechConfig)
    study: StudyConfig | None = None
    montecarlo: MonteCarloConfig | None = None
    beamformer: BeamformerConfig = Field(default_factory=BeamformerConfig)
    motion: MotionConfig | None = None
    robustness: RobustnessConfig | None = None
    localization: LocalizationConfig | None = None
    metrics: list[str] = Field(default_factory=lambda: ["fwsegsnr", "si_sdr"])

    _path: str | None = PrivateAttr(None)

    @field_validator("plugins", mode="before")
    @classmethod
    def _plugins(cls, v, info: ValidationInfo):
        if not isinstance(v, (list, tuple)) or not all(isinstance(p, str) and p for p in v):
            raise ValueError("must be a list of plugin files (.py, relative to the scenario) "
                             f"or module names (got {short(v)})")
        specs = tuple(resolve_plugin(p, base_dir(info)) for p in v)
        try:
            import_plugins(specs)
        except ScenarioError as exc:
            raise ValueError(exc.problems[0][1]) from None
        return specs

    @field_validator("scene_generator", mode="before")
    @classmethod
    def _generator(cls, v):
        return {"name": v} if isinstance(v, str) else v

    @field_validator("metrics")
    @classmethod
    def _metrics(cls, v):
        known = (*METRICS, *RESERVED)
        if not v:
            raise ValueError(f"must list at least one of {', '.join(known)}")
        if len(set(v)) != len(v):
            raise ValueError(f"metrics must be distinct (got {v})")
        unknown = [((i,), f"unknown metric {short(m)}; pass one of {', '.join(known)} (or "
                    "register your own in a plugin, see 'plugins')")
                   for i, m in enumerate(v) if m not in known]
        if unknown:
            raise Problems(unknown)
        absent = [((i,), msg) for i, m in enumerate(v) if (msg := metric_problem(m))]
        if absent:
            raise Problems(absent)
        return v

    @model_validator(mode="after")
    def _probe_metrics(self):
        # a plugin's metric tried once on a test signal: one that raises or returns no
        # finite float is refused now, by name, not after the renders
        problems = [(("metrics", i), msg) for i, m in enumerate(self.metrics)
                    if m in METRICS and not is_builtin(METRICS[m])
                    for msg in [probe_metric(METRICS[m], self.fs)] if msg]
        if problems:
            raise Problems(problems)
        return self

    @model_validator(mode="after")
    def _cross(self):
        problems = []
        # --- sources -------------------------------------------------------
        if self.generator_name == "grid":   # sources beside a grid: fixed extra interferers
            problems += [(("sources", i, "role"), "beside a 'study' grid a source is a fixed "
                          "extra interferer (the grid places the target); pass role: "
                          "interferer") for i, s in enumerate(self.sources)
                         if s.role != "interferer"]
            problems += [(("sources", i, "name"), f"{s.name!r} is a name of the grid's own "
                          "sources; pick another") for i, s in enumerate(self.sources)
                         if s.name in ("target", "interferer")]
        names = {}
        for i, f in enumerate(self.noise):
            other = [s.name for s in self.sources] + (["target", "interferer"]
                                                      if self.study is not None else [])
            if f.name in names or f.name in other:
                problems.append((("noise", i, "name"), f"duplicate source name {f.name!r}; "
                                 "give each source and noise field its own name"))
            names.setdefault(f.name, i)
        problems += generator_problems(self)
        if self.robustness is not None and self.study is None:
            problems.append((("robustness",), "needs a 'study' grid (its scenes are swept)"))
        if self.montecarlo is not None:
            problems += montecarlo_problems(self)
        elif self.generator_name == "sources":
            if not self.sources:
                problems.append((("sources",), "list at least one source (or give a 'study' "
                                 "grid or a scene_generator)"))
            elif not any(s.role == "target" for s in self.sources):
                problems.append((("sources",), "needs at least one source with role 'target'"))
            seen = {}
            for i, s in enumerate(self.sources):
                if s.name in seen:
                    problems.append((("sources", i, "name"), f"duplicate source name {s.name!r}"
                                     f" (also sources[{seen[s.name]}])"))
                seen.setdefault(s.name, i)
        if self.room.mesh is not None:
            mesh_msg = ("directional sources need a shoebox room (dimensions_m); a mesh "
                        "room supports only 'omni'")
            for i, s in enumerate(self.sources):
                if s.directivity is not None and s.directivity.pattern != "omni":
                    problems.append((("sources", i, "directivity", "pattern"), mesh_msg))
            if self.study is not None and not self.study.directivity_spec.is_omni:
                problems.append((("study", "source_directivity"), mesh_msg))
        if self.head.model == "sofa" and self.head.sofa_path is not None:
            # (an unreadable file is reported in full by SofaHead when the head is built)
            file_fs = sofa_sampling_rate(self.head.sofa_path)
            if isinstance(file_fs, float) and file_fs < self.fs:
                problems.append((("head", "sofa_path"), (
                    f"the SOFA file is sampled at {file_fs:g} Hz: its responses end at "
                    f"{file_fs / 2:g} Hz, below fs / 2 = {self.fs / 2:g} Hz, and the upper "
                    f"band would be silent; pass fs <= {file_fs:g} or a SOFA file sampled "
                    f"at >= {self.fs:g} Hz")))
        if problems:
            raise Problems(problems)
        problems += generated_problems(self)
        if problems:
            raise Problems(problems)
        problems += scene_problems(self)
        if not problems and self.motion is not None:
            if self.montecarlo is not None:
                problems.append((("motion",), "a Monte-Carlo scenario cannot move (remove "
                                 "'motion' or 'montecarlo')"))
            else:
                problems += motion_problems(self)
        if not problems and self.localization is not None:
            problems += localization_problems(self)
        if not problems:
            problems += look_problems(self)
        if "asr" in self.metrics and (self.study is None or self.motion is not None
                                      or self.robustness is not None):
            problems.append((("metrics",), "'asr' is scored by the study only (python -m "
                             "sim.run with a 'study' section, no motion or robustness); "
                             "remove it here"))
        if "asr" in self.metrics and self.study is not None and not problems:
            msg = transcript_problem(self.speech.target)
            if msg:
                problems.append((("speech", "target"), f"metric 'asr': {msg}"))
        if problems:
            raise Problems(problems)
        return self

    # -- scenes ------------------------------------------------------------------
    @property
    def path(self) -> str | None:
        """The file this scenario was loaded from (None if built from a dict)."""
        return self._path

    @property
    def generator_name(self) -> str:
        """The scene generator's name (:data:`sim.scenario.generators.SCENE_GENERATORS`):
        ``scene_generator.name``, else ``montecarlo`` / ``grid`` / ``sources``."""
        g = self.scene_generator
        return g.name if g is not None else default_generator(self)

    @property
    def generator_params(self) -> dict:
        """The keywords the scene generator is called with (``scene_generator.params``)."""
        g = self.scene_generator
        return dict(g.params) if g is not None else {}

    @property
    def n_scenes(self) -> int:
        if SCENE_GENERATORS[self.generator_name].kind == "trials":
            return 0                        # see montecarlo.trials / sim.batch
        if self.generator_name == "grid":
            return self.study.n_scenes
        return len(self._expand())

    def scenes(self) -> list["SceneSpec"]:
        """Every scene, from the scene generator: the study grid (target az x interferer
        theta x interferer az, in that nesting order), one scene made of ``sources``,
        or a plugin generator's scenes (:mod:`sim.scenario.generators`)."""
        return self._expand()

    def scene(self, index: int) -> "SceneSpec":
        scenes = self._expand()
        if not -len(scenes) <= index < len(scenes):
            raise IndexError(f"scene index {index} out of range (scenario has "
                             f"{len(scenes)} scenes, 0..{len(scenes) - 1})")
        return scenes[index]

    def _expand(self) -> list["SceneSpec"]:
        return expand_scenes(self)
