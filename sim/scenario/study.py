"""The study grid and the beamformer sections of a scenario.

``study``: the two-speaker grid of ``python -m sim.run``. ``beamformer``: the methods a
run compares (names of :data:`beamforming.METHODS`), each with its own parameters, and
the FIR length that realises every design.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import Field, ValidationError, ValidationInfo, field_validator, model_validator

from beamforming.registry import METHODS, describe_params, effective_params, method_params
from sim.limits import MAX_LEVEL_DB
from sim.localize.registry import LOCALIZERS
from sim.radiation.spec import PATTERNS, DirectivitySpec
from sim.scenario.errors import Problems, short, translate
from sim.scenario.fields import Section, angles, finite, step_divides_180
from sim.scenario.sections import DirectivityConfig

__all__ = ["StudyConfig", "BeamformerConfig", "DEFAULT_METHODS", "SHARED_PARAMS",
           "LOOKS", "RENAMED_KEYS", "localiser_name"]

#: The methods of a scenario without a ``methods`` list: the study's two designs.
DEFAULT_METHODS = ("rlsfi_1d", "rlsfi_2d")
#: Most repetitions of a study grid a scenario may ask for (each one is a full run).
MAX_REPETITIONS = 50
#: Where a static study's looks come from (``study.looks``; sim.evaluate.looks): the
#: true target direction, or the direction localised from the scene's mixture.
LOOKS = ("oracle", "estimated")
#: Study keys renamed so that "steering" means only pointing the beam: old -> new.
RENAMED_KEYS = {"steering": "looks", "steering_method": "look_method",
                "steering_duration_s": "look_duration_s",
                "steering_vote_frame_s": "look_vote_frame_s"}
#: Section-level parameters that apply to every listed method that has them.
SHARED_PARAMS = ("wng_db", "beamwidth_deg", "grid_step_deg")
#: The sphere grid a study localises on (``study.looks: estimated``) where
#: ``beamformer.grid_step_deg`` is not given, deg (2522 directions).
DEFAULT_GRID_STEP_DEG = 5.0


def localiser_name(v):
    """``v`` if it names a localiser of :data:`sim.localize.registry.LOCALIZERS` (the
    package's own and those of the scenario's plugins)."""
    if not isinstance(v, str) or v not in LOCALIZERS:
        raise ValueError(f"must be a localiser, one of {', '.join(LOCALIZERS)} "
                         f"(got {short(v)}; register your own in a plugin, see 'plugins')")
    return v


class StudyConfig(Section):
    """The reference two-speaker grid: one target and one interferer per scene."""

    target_azimuths_deg: list[float] = Field(default_factory=lambda: [0.0, 30.0, 60.0, 90.0,
                                                                      120.0, 150.0, 180.0])
    target_theta_deg: float = 90.0
    target_distance_m: float = Field(1.0, gt=0)
    interferer_azimuths_deg: list[float] = Field(default_factory=lambda: [15.0, 45.0, 75.0,
                                                                          105.0, 135.0, 165.0])
    interferer_theta_deg: list[float] = Field(default_factory=lambda: [90.0, 73.3])
    interferer_horizontal_distance_m: float = Field(1.0, gt=0)
    target_level_db: float = Field(0.0, ge=-MAX_LEVEL_DB, le=MAX_LEVEL_DB)
    interferer_level_db: float = Field(0.0, ge=-MAX_LEVEL_DB, le=MAX_LEVEL_DB)
    source_directivity: Any = "omni"      # a pattern name or a directivity section
    #: Independent repetitions of the grid, each with its own seed (speech material,
    #: diffuse tail, random draws; :func:`sim.evaluate.plan.repetition_seed`); the 95 %
    #: intervals of the report are t intervals over them (:mod:`sim.stats`).
    repetitions: int = Field(1, ge=1, le=MAX_REPETITIONS)
    #: Repetitions of a ``--quick`` run (None: ``repetitions``). The talker pair, drawn
    #: per repetition, is a random factor whose few levels move the gains more than the
    #: speech's length does, so a quick run needs as many repetitions as a full one
    #: for the same interval; ``with_repetitions`` (sim.evaluate.plan) sets both.
    quick_repetitions: int | None = Field(None, ge=1, le=MAX_REPETITIONS)
    #: The metrics' reference: ``image`` (the target's reverberant image in the same
    #: channel, the study's) or ``direct`` (its direct path and early reflections up to
    #: ``reference_early_s`` after the direct sound, through the same channel).
    reference: Literal["image", "direct"] = "image"
    reference_early_s: float = Field(0.05, gt=0, le=0.5)
    #: Where the beamformers' looks come from, one run per entry (:data:`LOOKS`).
    looks: list[str] = Field(default_factory=lambda: ["oracle"])
    look_method: str = "srp_phat"         # a localiser of sim.localize.LOCALIZERS
    look_duration_s: float = Field(4.0, gt=0, le=60)
    look_vote_frame_s: float | None = Field(0.064, gt=0, le=1)
    #: Which estimate is the target (sim.localize.selection): wake, front, loudest, or
    #: oracle (the estimate nearest the truth: identity given).
    target_selection: Literal["wake", "front", "loudest", "oracle"] = "wake"
    #: How long the target speaks alone before the others (``wake``), s.
    wake_s: float = Field(1.0, gt=0, le=10)
    #: The number of talkers the localiser looks for: estimated from the votes, or
    #: known (the true count given to the robot; labelled in every table).
    n_sources: Literal["estimated", "known"] = "estimated"

    @model_validator(mode="before")
    @classmethod
    def _renamed(cls, data):
        if isinstance(data, dict):
            old = [k for k in RENAMED_KEYS if k in data]
            if old:
                raise Problems([((k,), f"was renamed: write '{RENAMED_KEYS[k]}' instead of "
                                 f"'{k}'") for k in old])
        return data

    @field_validator("looks", mode="before")
    @classmethod
    def _looks(cls, v):
        v = [v] if isinstance(v, str) else v
        if not isinstance(v, list) or not v or any(x not in LOOKS for x in v):
            raise ValueError(f"must be one of {', '.join(LOOKS)} or a list of "
                             f"them (got {short(v)})")
        if len(set(v)) != len(v):
            raise ValueError(f"the looks must be distinct (got {short(v)})")
        return v

    @field_validator("look_method")
    @classmethod
    def _look_method(cls, v):
        return localiser_name(v)

    @model_validator(mode="after")
    def _count_from_votes(self):
        if "estimated" in self.looks and self.look_vote_frame_s is None \
                and self.n_sources == "estimated":
            raise Problems([(("look_vote_frame_s",), (
                "the number of talkers is estimated from short-frame votes: give "
                "look_vote_frame_s (e.g. 0.064) or set n_sources: known"))])
        return self

    @field_validator("source_directivity", mode="before")
    @classmethod
    def _directivity(cls, v, info: ValidationInfo):
        if isinstance(v, dict):
            try:
                d = DirectivityConfig.model_validate(v, context=info.context)
            except ValidationError as e:
                raise Problems([((path,), msg) for err in e.errors()
                                for path, msg in translate(err, DirectivityConfig)]) from None
            if d.facing != "head":
                raise Problems([(("facing",), "every study source faces the head: leave "
                                 "'facing' out (or 'head')")])
            return d
        if not isinstance(v, str) or v not in PATTERNS:
            raise ValueError(f"must be one of {', '.join(repr(p) for p in PATTERNS)} or a "
                             f"directivity section (got {short(v)})")
        try:
            DirectivitySpec(v).model()
        except ValueError as e:
            raise ValueError(f"{e}; give a section with the pattern's parameters "
                             "(see scenarios/README.md)") from None
        return v

    @property
    def directivity_spec(self) -> DirectivitySpec:
        """Every study source's pattern (each faces the head centre)."""
        d = self.source_directivity
        return d.spec if isinstance(d, DirectivityConfig) else DirectivitySpec(d)

    @field_validator("target_azimuths_deg", "interferer_azimuths_deg")
    @classmethod
    def _az(cls, v):
        return angles(v, -360.0, 360.0)

    @field_validator("interferer_theta_deg")
    @classmethod
    def _th(cls, v):
        # theta = 0 or 180 would put the interferer infinitely high at a finite
        # horizontal distance.
        v = angles(v, 0.0, 180.0, "polar angle")
        bad = [((i,), f"polar angle must lie strictly between 0 and 180 deg (got {x!r})")
               for i, x in enumerate(v) if x <= 0.0 or x >= 180.0]
        if bad:
            raise Problems(bad)
        return v

    @field_validator("target_theta_deg")
    @classmethod
    def _tth(cls, v):
        if not (math.isfinite(v) and 0.0 <= v <= 180.0):
            raise ValueError(f"polar angle must lie in [0, 180] deg (got {v!r})")
        return v

    @field_validator("target_distance_m", "interferer_horizontal_distance_m",
                     "target_level_db", "interferer_level_db")
    @classmethod
    def _fin(cls, v):
        return finite(v)

    @property
    def n_scenes(self) -> int:
        return (len(self.target_azimuths_deg) * len(self.interferer_theta_deg)
                * len(self.interferer_azimuths_deg))


def _numeric(x) -> bool:
    """A method parameter from YAML: a finite number, null, or (nested) lists of them."""
    if x is None:
        return True
    if isinstance(x, (list, tuple)):
        return len(x) > 0 and all(_numeric(y) and y is not None for y in x)
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _plain(x):
    """Numbers as floats, lists as tuples (hashable, as the methods' own defaults)."""
    if isinstance(x, (list, tuple)):
        return tuple(_plain(y) for y in x)
    return None if x is None else float(x)


class BeamformerConfig(Section):
    """The beamformers a run compares and the FIR length that realises them.

    ``methods`` lists names of :data:`beamforming.METHODS`; an entry may instead be a
    one-key mapping ``{name: {param: value, ...}}`` with that method's own parameters.
    Output columns are ``<method>_db``.

    Precedence of a method's parameters (:func:`beamforming.registry.effective_params`),
    lowest first: the method's own default; ``wng_db``, ``beamwidth_deg`` or
    ``grid_step_deg`` *written in this section*, for every listed method that has that
    parameter; the method's own entry. A value the section does not write (None) sets
    nothing: each method keeps its own default (``rlsfi_*``: -20 dB, 20 deg, 5 deg;
    ``mvdr_oracle``: no WNG bound). :meth:`describe` prints the effective values.
    """

    methods: list[Any] = Field(default_factory=lambda: list(DEFAULT_METHODS))
    wng_db: float | None = None
    fir_length: int = Field(1024, ge=16)
    beamwidth_deg: float | None = Field(None, gt=0, le=180)
    grid_step_deg: float | None = Field(None, gt=0, le=90)

    @model_validator(mode="before")
    @classmethod
    def _renamed(cls, data):
        if isinstance(data, dict) and "designs" in data:
            raise Problems([(("designs",), "was renamed: list the methods instead, e.g. "
                             "'methods: [rlsfi_1d, rlsfi_2d]' for designs [1d, 2d]")])
        return data

    @field_validator("methods")
    @classmethod
    def _methods(cls, v):
        if not v:
            raise ValueError(f"must list at least one method of {', '.join(METHODS)}")
        problems, out, seen = [], [], set()
        for i, item in enumerate(v):
            name, params = item, {}
            if isinstance(item, dict):
                if len(item) != 1:
                    problems.append(((i,), "a method with parameters is a one-key mapping "
                                     f"{{name: {{param: value}}}} (got {short(item)})"))
                    continue
                name, params = next(iter(item.items()))
                params = {} if params is None else params
                if not isinstance(params, dict):
                    problems.append(((i, str(name)), "parameters must be a mapping "
                                     f"{{param: value}} (got {short(params)})"))
                    continue
            if not isinstance(name, str) or name not in METHODS:
                problems.append(((i,), f"unknown beamformer method {short(name)}; pass one "
                                 f"of {', '.join(METHODS)}"))
                continue
            if name in seen:
                problems.append(((i,), f"method {name!r} is listed twice"))
                continue
            seen.add(name)
            known = method_params(name)
            for k, x in params.items():
                if k not in known:
                    problems.append(((i, name, str(k)), f"{name} has no parameter {k!r}; its "
                                     f"parameters are {', '.join(known) or 'none'}"))
                elif not _numeric(x):
                    problems.append(((i, name, str(k)), "must be a finite number, null or "
                                     f"a list of numbers (got {short(x)})"))
            out.append({name: {k: _plain(x) for k, x in params.items()}})
        if problems:
            raise Problems(problems)
        return out

    @field_validator("wng_db")
    @classmethod
    def _wng(cls, v):
        return None if v is None else finite(v)

    @field_validator("grid_step_deg")
    @classmethod
    def _step(cls, v):
        return None if v is None else step_divides_180(v)

    @model_validator(mode="after")
    def _params(self):
        problems = []
        for i, (name, params) in enumerate(self.method_params().items()):
            step = params.get("grid_step_deg")
            if step is not None and step != self.grid_step_deg:
                try:
                    step_divides_180(step)
                except ValueError as exc:
                    problems.append((("methods", i, name, "grid_step_deg"), str(exc)))
            bw = params.get("beamwidth_deg")
            if bw is not None and not 0.0 < bw <= 180.0:
                problems.append((("methods", i, name, "beamwidth_deg"),
                                 f"must lie in (0, 180] deg (got {bw!r})"))
        if problems:
            raise Problems(problems)
        return self

    @property
    def names(self) -> tuple[str, ...]:
        """The listed method names, in order."""
        return tuple(next(iter(m)) for m in self.methods)

    @property
    def shared(self) -> dict:
        """The section values written for every method: ``{param: value}``."""
        return {k: float(getattr(self, k)) for k in SHARED_PARAMS
                if getattr(self, k) is not None}

    @property
    def sphere_grid_step_deg(self) -> float:
        """The sphere grid step a study localises on: ``grid_step_deg``, else
        :data:`DEFAULT_GRID_STEP_DEG`."""
        return DEFAULT_GRID_STEP_DEG if self.grid_step_deg is None else self.grid_step_deg

    def method_params(self) -> dict[str, dict]:
        """``{method: parameters}`` for :func:`beamforming.design_weights`: the values
        the section or the method's entry sets (:func:`effective_params`; the method's
        own defaults fill the rest in the design)."""
        out = {}
        for m in self.methods:
            name, own = next(iter(m.items()))
            out[name] = {k: v for k, (v, src) in effective_params(
                name, shared=self.shared, entry=own).items() if src != "default"}
        return out

    def describe(self) -> str:
        """One line per listed method with every effective parameter, and where a value
        replaces the method's own default, whence (``beamformer.wng_db`` or its entry)."""
        return "\n".join(
            f"{name}: " + describe_params(name, shared=self.shared, entry=own,
                                          shared_name="beamformer section")
            for name, own in (next(iter(m.items())) for m in self.methods))
