"""Scenes: the sources of one simulation placed in the room and in the head frame.

:func:`expand_scenes` turns a validated scenario into its :class:`SceneSpec` list
through its scene generator (:mod:`sim.scenario.generators`: the study grid
``grid``, the one scene of its ``sources``, a plugin's), which :mod:`sim.scene`
renders.
Geometry follows :mod:`sim.geometry`; the head orientation ``R`` maps the head frame to
the room frame.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim.geometry import Directions
from sim.scenario.generators import SCENE_GENERATORS, SceneGenerator, add_generator

__all__ = ["SceneSource", "SceneSpec", "expand_scenes", "place_source", "grid_scenes",
           "sources_scene", "fixed_sources"]


@dataclass(frozen=True)
class SceneSource:
    """A source placed in a scene.

    ``position_m`` is in room coordinates; ``azimuth_deg``, ``theta_deg`` and
    ``distance_m`` give its direction (from the head towards the source) and distance
    in the head frame. ``directivity`` is the source's pattern and ``facing`` its
    on-axis direction in the room frame (None: pointing at the head centre).
    """

    name: str
    role: str
    position_m: np.ndarray
    azimuth_deg: float
    theta_deg: float
    distance_m: float
    speech: str
    level_db: float = 0.0
    directivity: str = "omni"               # pattern (sim.radiation.spec.PATTERNS)
    facing: tuple | None = None             # room-frame unit vector; None: the head centre
    directivity_spec: Any = None            # DirectivitySpec with parameters; None: by name

    @property
    def direction(self) -> Directions:
        return Directions.from_degrees(self.azimuth_deg, self.theta_deg)


def source_rel(name, role, az_deg, theta_deg, dist, head, rot, speech, level) -> SceneSource:
    v = Directions.from_degrees(az_deg, theta_deg).vectors[0] * dist
    pos = head + rot @ v
    return SceneSource(name, role, pos, float(np.mod(az_deg, 360.0)), float(theta_deg),
                       float(dist), speech, float(level))


def source_abs(name, role, position, head, rot, speech, level) -> SceneSource:
    pos = np.asarray(position, dtype=float)
    v = rot.T @ (pos - head)
    dist = float(np.linalg.norm(v))
    if dist == 0.0:
        az, th = 90.0, 90.0
    else:
        d = Directions.from_vectors(v)
        az, th = float(d.azimuth_deg[0]), float(d.theta_deg[0])
    return SceneSource(name, role, pos, az, th, dist, speech, float(level))


@dataclass(frozen=True)
class SceneSpec:
    """One scene to simulate: the sources with positions and head-frame directions.

    ``target_azimuth_deg``, ``interferer_azimuth_deg`` and ``interferer_theta_deg``
    are the study coordinates (None for a scene built from ``sources``).
    """

    index: int
    label: str
    sources: tuple[SceneSource, ...]
    target_azimuth_deg: float | None = None
    interferer_azimuth_deg: float | None = None
    interferer_theta_deg: float | None = None
    _locs: tuple = field(default=(), repr=False, compare=False)

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.sources]

    @property
    def roles(self) -> dict[str, str]:
        return {s.name: s.role for s in self.sources}

    @property
    def positions(self) -> dict[str, np.ndarray]:
        return {s.name: s.position_m for s in self.sources}

    @property
    def speech(self) -> dict[str, str]:
        return {s.name: s.speech for s in self.sources}

    @property
    def levels_db(self) -> dict[str, float]:
        return {s.name: s.level_db for s in self.sources}

    @property
    def targets(self) -> list[SceneSource]:
        return [s for s in self.sources if s.role == "target"]

    @property
    def interferers(self) -> list[SceneSource]:
        return [s for s in self.sources if s.role == "interferer"]

    def source(self, name: str) -> SceneSource:
        for s in self.sources:
            if s.name == name:
                return s
        raise KeyError(f"scene {self.label!r} has no source {name!r} (has {self.names})")


def place_source(scenario, name: str, role: str, azimuth_deg: float | None = None,
                 theta_deg: float = 90.0, distance_m: float | None = None, *,
                 position_m=None, level_db: float = 0.0, speech: str | None = None
                 ) -> SceneSource:
    """A talker of a generated scene, placed against ``scenario``'s head.

    Either head-relative (``azimuth_deg``, ``theta_deg`` in the head frame, deg;
    ``distance_m`` from the head centre, m; default
    :data:`sim.scenario.fields.DEFAULT_SOURCE_DISTANCE_M`) or at ``position_m`` (room
    frame, m). ``speech`` defaults to the scenario's ``speech.<role>``; ``level_db``
    is the dry level (dB, as ``sources[].level_db``). ``role``: ``target`` or
    ``interferer``.
    """
    if role not in ("target", "interferer"):
        raise ValueError(f"source {name!r}: role must be 'target' or 'interferer' (got "
                         f"{role!r})")
    head = np.asarray(scenario.head.position_m, dtype=float)
    rot = scenario.head.rotation
    speech = speech or getattr(scenario.speech, role)
    if position_m is not None:
        return source_abs(name, role, position_m, head, rot, speech, level_db)
    if azimuth_deg is None:
        raise ValueError(f"source {name!r}: give azimuth_deg (or position_m)")
    from sim.scenario.fields import DEFAULT_SOURCE_DISTANCE_M
    dist = DEFAULT_SOURCE_DISTANCE_M if distance_m is None else distance_m
    return source_rel(name, role, float(azimuth_deg), float(theta_deg), float(dist), head,
                      rot, speech, level_db)


def fixed_sources(sc, directivity: bool = True) -> tuple[list[SceneSource], list[tuple]]:
    """The scenario's ``sources`` placed against its head, and their locations: every
    scene of ``sources``, the fixed extra talkers beside a grid (``directivity=False``:
    the grid's sources radiate with ``study.source_directivity``)."""
    head = np.asarray(sc.head.position_m, dtype=float)
    rot = sc.head.rotation
    srcs, locs = [], []
    for i, s in enumerate(sc.sources):
        speech = s.speech or getattr(sc.speech, s.role)
        d = s.directivity if directivity else None
        dkw = {} if d is None else dict(
            directivity=d.pattern, directivity_spec=d.spec,
            facing=None if d.facing_vector is None else tuple(d.facing_vector))
        if s.position_m is not None:
            src = source_abs(s.name, s.role, s.position_m, head, rot, speech, s.level_db)
            locs.append(("sources", i, "position_m"))
        else:
            theta = 90.0 if s.theta_deg is None else s.theta_deg
            src = source_rel(s.name, s.role, s.azimuth_deg, theta, s.distance_m, head, rot,
                             speech, s.level_db)
            locs.append(("sources", i))
        srcs.append(dataclasses.replace(src, **dkw) if dkw else src)
    return srcs, locs


def sources_scene(sc) -> list[SceneSpec]:
    """The generator ``sources``: one scene made of the scenario's ``sources``."""
    srcs, locs = fixed_sources(sc)
    label = "_".join(f"{s.name}" for s in srcs)
    return [SceneSpec(0, label, tuple(srcs), _locs=tuple(locs))]


def grid_scenes(sc) -> list[SceneSpec]:
    """The generator ``grid``: the ``study`` section's target az x interferer theta x
    interferer az (in that nesting order), one target and one interferer per scene,
    the scenario's ``sources`` as fixed extra interferers in every scene."""
    head = np.asarray(sc.head.position_m, dtype=float)
    rot = sc.head.rotation
    st = sc.study
    extras, extra_locs = fixed_sources(sc, False)   # 'sources' beside the grid: in every scene
    out = []
    k = 0
    for ti, taz in enumerate(st.target_azimuths_deg):
        for hi, ith in enumerate(st.interferer_theta_deg):
            for ii, iaz in enumerate(st.interferer_azimuths_deg):
                t_dist = st.target_distance_m
                i_dist = st.interferer_horizontal_distance_m / math.sin(math.radians(ith))
                target = source_rel("target", "target", taz, st.target_theta_deg, t_dist,
                                     head, rot, sc.speech.target, st.target_level_db)
                interf = source_rel("interferer", "interferer", iaz, ith, i_dist, head,
                                     rot, sc.speech.interferer, st.interferer_level_db)
                spec = st.directivity_spec
                if not spec.is_omni:                    # both face the head
                    target = dataclasses.replace(target, directivity=spec.pattern,
                                                 directivity_spec=spec)
                    interf = dataclasses.replace(interf, directivity=spec.pattern,
                                                 directivity_spec=spec)
                label = f"t{taz:03g}_i{iaz:03g}_th{ith:g}"
                out.append(SceneSpec(
                    k, label, (target, interf, *extras), target_azimuth_deg=taz,
                    interferer_azimuth_deg=iaz, interferer_theta_deg=ith,
                    _locs=(("study", "target_azimuths_deg", ti),
                           ("study", "interferer_azimuths_deg", ii), *extra_locs)))
                k += 1
    return out


add_generator(SceneGenerator(
    "grid", grid_scenes, section="study",
    description="the paper's grid (study section): target azimuths x interferer polar "
                "angles x interferer azimuths, one target and one interferer per scene"))
add_generator(SceneGenerator(
    "sources", sources_scene,
    description="one scene of the scenario's sources (any number of talkers, any roles)"))


def _checked(name: str, scenes, study: bool) -> list[SceneSpec]:
    """A generator's output checked and re-indexed; a source without a location in
    the scenario is reported at ``scene_generator``; under a ``study`` the scene's
    study coordinates default to the first target's and the first interferer's
    directions (its tables need them)."""
    if not isinstance(scenes, (list, tuple)) or not scenes:
        raise ValueError(f"generator {name!r} returned {type(scenes).__name__}, not a "
                         "non-empty list of SceneSpec")
    out, labels = [], set()
    for k, s in enumerate(scenes):
        if not isinstance(s, SceneSpec) or not s.sources or not all(
                isinstance(x, SceneSource) for x in s.sources):
            raise ValueError(f"generator {name!r}: scene {k} is not a SceneSpec of "
                             "SceneSource (use sim.scenario.place_source)")
        names = [x.name for x in s.sources]
        if len(set(names)) != len(names):
            raise ValueError(f"generator {name!r}: scene {k} ({s.label!r}) repeats a "
                             f"source name ({names})")
        if not s.targets:
            raise ValueError(f"generator {name!r}: scene {k} ({s.label!r}) has no source "
                             "with role 'target'")
        if s.label in labels:
            raise ValueError(f"generator {name!r}: two scenes are labelled {s.label!r}")
        labels.add(s.label)
        t, i = s.targets[0], (s.interferers[0] if s.interferers and study else None)
        if not study:
            t = None
        out.append(dataclasses.replace(
            s, index=k,
            target_azimuth_deg=(s.target_azimuth_deg if s.target_azimuth_deg is not None
                                or t is None else t.azimuth_deg),
            interferer_azimuth_deg=(s.interferer_azimuth_deg
                                    if s.interferer_azimuth_deg is not None or i is None
                                    else i.azimuth_deg),
            interferer_theta_deg=(s.interferer_theta_deg
                                  if s.interferer_theta_deg is not None or i is None
                                  else i.theta_deg),
            _locs=s._locs if len(s._locs) == len(s.sources) else
            (("scene_generator",),) * len(s.sources)))
    return out


def expand_scenes(sc) -> list[SceneSpec]:
    """Every scene of scenario ``sc``, from its scene generator
    (:attr:`Scenario.generator_name`, :data:`SCENE_GENERATORS`): the study grid (target
    az x interferer theta x interferer az, in that nesting order), the one scene of
    ``sources``, a plugin's scenes; none for a ``trials`` generator (``montecarlo``:
    its trials are drawn by :mod:`sim.batch`)."""
    gen = SCENE_GENERATORS[sc.generator_name]
    if gen.kind == "trials":           # trials are drawn by sim.batch, not expanded
        return []
    if gen.name == "grid":
        return gen.function(sc)
    study = sc.study is not None
    if gen.name == "sources":           # (the study's coordinates filled under a study)
        return _checked(gen.name, gen.function(sc), study) if study else gen.function(sc)
    return _checked(gen.name, gen.function(sc, **sc.generator_params), study)
