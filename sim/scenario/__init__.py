"""Scenario files: a pydantic schema for the YAML that describes a simulation.

A scenario says which head (and microphones), which room, which sources and speech,
and which beamformer methods and metrics a run uses. :func:`load_scenario` reads a
YAML file and validates it completely before any acoustic work is done; every problem
is reported as one line ``<file>: <field path>: <what is wrong>`` in a single
:class:`ScenarioError` (a ``ValueError``), never as a raw pydantic or YAML traceback.

Units: degrees in ``*_deg`` names, metres in ``*_m``, seconds in ``*_s``, decibels in
``*_db``; fs in Hz. Every section forbids unknown keys. ``scenarios/README.md`` is the
reference of every field; :meth:`Scenario.scenes` expands a scenario into the
:class:`SceneSpec` list that :mod:`sim.scene` renders.

Geometry follows :mod:`sim.geometry`: azimuth from +x towards +y, theta the polar
angle from +z (90 = horizontal), the head frame faces +y, and the head orientation
``yaw/pitch/roll`` gives ``R = rotation_matrix(yaw, pitch, roll)`` (head frame ->
room frame), so yaw 0 faces +y in the room.

Modules: :mod:`~sim.scenario.errors` (one line per problem), :mod:`~sim.scenario.fields`
(limits, shared field checks), :mod:`~sim.scenario.sections` (room, head, sources,
speech), :mod:`~sim.scenario.study` (study grid, beamformer methods),
:mod:`~sim.scenario.montecarlo` (distributions), :mod:`~sim.scenario.checks` (geometry
across sections), :mod:`~sim.scenario.generators` (the scene generators by name),
:mod:`~sim.scenario.scenes` (scene expansion, the ``grid`` and ``sources`` generators),
:mod:`~sim.scenario.draws` (the ``montecarlo`` generator),
:mod:`~sim.scenario.generator_checks` (``scene_generator:`` against the sections),
:mod:`~sim.scenario.model` (:class:`Scenario`), :mod:`~sim.scenario.load` (YAML).
"""

from sim.limits import CLEARANCE_M, MIN_ABSORPTION, SOURCE_WALL_MARGIN_M
from sim.scenario.errors import ScenarioError
from sim.scenario.fields import (
    DEFAULT_HEAD_RADIUS_M,
    DEFAULT_SOURCE_DISTANCE_M,
    DIRECTIVITY_PATTERNS,
    OCTAVE_BANDS_HZ,
    WALLS,
    derive_seed,
)
from sim.scenario.generators import SCENE_GENERATORS, SceneGenerator, register_scene_generator
from sim.scenario.head import HeadConfig, MismatchConfig
from sim.scenario.load import load_scenario, parse_scenario
from sim.scenario.model import Scenario
from sim.scenario.montecarlo import (
    Distribution,
    MCInterferersConfig,
    MCRoomConfig,
    MCTargetConfig,
    MonteCarloConfig,
    param_support,
    sample_param,
)
from sim.scenario.motion import MotionConfig
from sim.scenario.robustness import PerturbationLevel, RobustnessConfig
from sim.scenario.scenes import SceneSource, SceneSpec, place_source
from sim.scenario.sections import DirectivityConfig, RoomConfig, SourceConfig, SpeechConfig
from sim.scenario.study import DEFAULT_METHODS, BeamformerConfig, StudyConfig

__all__ = [
    "ScenarioError", "Scenario", "RoomConfig", "HeadConfig", "MismatchConfig",
    "SourceConfig", "DirectivityConfig", "DIRECTIVITY_PATTERNS", "SpeechConfig", "StudyConfig",
    "BeamformerConfig", "DEFAULT_METHODS",
    "Distribution", "MonteCarloConfig", "MCTargetConfig", "MCInterferersConfig", "MCRoomConfig",
    "PerturbationLevel", "RobustnessConfig",
    "param_support", "sample_param",
    "MotionConfig", "SceneSource", "SceneSpec", "place_source", "SCENE_GENERATORS",
    "SceneGenerator", "register_scene_generator", "load_scenario", "parse_scenario", "derive_seed",
    "WALLS", "OCTAVE_BANDS_HZ", "SOURCE_WALL_MARGIN_M", "CLEARANCE_M", "MIN_ABSORPTION",
    "DEFAULT_HEAD_RADIUS_M", "DEFAULT_SOURCE_DISTANCE_M",
]
