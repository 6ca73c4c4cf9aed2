"""Scene generators by name: what turns a scenario into its scenes.

A scene generator is selected by the scenario's ``scene_generator:`` (a name, or
``{name: ..., params: {...}}``); without it a scenario with a ``study`` section uses
``grid`` (the paper's target x interferer grid), one with a ``montecarlo`` section
``montecarlo`` (the batch's random draws) and any other ``sources`` (the one scene of
its ``sources``). Two kinds:

- ``scenes``: ``function(scenario, **params) -> list[SceneSpec]``, every scene of the
  scenario (the study, ``sim.render``, ``python -m sim.localize scenes``). ``grid``,
  ``sources`` and every plugin generator (:func:`register_scene_generator`); a plugin
  places its sources with :func:`sim.scenario.scenes.place_source`.
- ``trials``: ``function(scenario, i) -> dict``, the parameters of trial ``i`` drawn
  from (seed, i) alone, and ``trial_scenario(scenario, params) -> dict``, the one-scene
  scenario of a trial (``sim.batch``). ``montecarlo`` (:mod:`sim.scenario.draws`),
  which reads its distributions from the ``montecarlo`` section.

The scenes a generator returns are checked when the scenario loads
(:func:`sim.scenario.scenes.expand_scenes`): geometry, speech, names and, under a
study, one target and at least one interferer per scene.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["SceneGenerator", "SCENE_GENERATORS", "GENERATOR_KINDS",
           "register_scene_generator", "add_generator", "default_generator"]

#: What a generator makes: a list of scenes, or trials drawn one by one.
GENERATOR_KINDS = ("scenes", "trials")


@dataclass(frozen=True)
class SceneGenerator:
    """A registered scene generator.

    Attributes
    ----------
    name : str
        What ``scene_generator:`` names.
    function : callable
        ``scenes``: ``(scenario, **params) -> list[SceneSpec]``; ``trials``:
        ``(scenario, i) -> dict`` (plain JSON types).
    description : str
        One line for ``python -m sim.run --list``.
    kind : str
        One of :data:`GENERATOR_KINDS`.
    trial_scenario : callable or None
        ``trials`` only: ``(scenario, params) -> dict``, the trial's one-scene scenario
        (validated by the caller, :func:`sim.batch.draws.trial_scenario`).
    section : str or None
        The scenario section the generator reads its settings from (``study``,
        ``montecarlo``); None: ``params`` only.
    """

    name: str
    function: Callable
    description: str
    kind: str = "scenes"
    trial_scenario: Callable | None = None
    section: str | None = None


#: Every scene generator by name (the built-ins ``grid``, ``sources``, ``montecarlo``
#: and those of the scenario's ``plugins:``).
SCENE_GENERATORS: dict[str, SceneGenerator] = {}


def add_generator(gen: SceneGenerator) -> SceneGenerator:
    """Register ``gen`` (a ValueError for a name that is taken or a bad entry)."""
    if not isinstance(gen.name, str) or not gen.name.isidentifier():
        raise ValueError(f"a scene generator's name is an identifier (got {gen.name!r})")
    if gen.name in SCENE_GENERATORS:
        raise ValueError(f"scene generator {gen.name!r} is registered already; pick "
                         "another name")
    if gen.kind not in GENERATOR_KINDS:
        raise ValueError(f"kind must be one of {', '.join(GENERATOR_KINDS)} (got {gen.kind!r})")
    if not callable(gen.function):
        raise ValueError(f"scene generator {gen.name!r}: the function is not callable")
    if (gen.kind == "trials") != callable(gen.trial_scenario):
        raise ValueError(f"scene generator {gen.name!r}: a 'trials' generator (only) "
                         "needs trial_scenario")
    if not isinstance(gen.description, str) or not gen.description.strip():
        raise ValueError(f"scene generator {gen.name!r} needs a description (one line)")
    SCENE_GENERATORS[gen.name] = gen
    return gen


def register_scene_generator(name: str, *, description: str):
    """Decorator: register ``function(scenario, **params) -> list[SceneSpec]`` as the
    scene generator ``name`` (kind ``scenes``).

    A scenario selects it with ``scene_generator: {name: <name>, params: {...}}``; the
    ``params`` are passed as keywords. Each scene is a :class:`sim.scenario.SceneSpec`
    whose sources are talkers placed by :func:`sim.scenario.scenes.place_source`; the
    scenario's ``noise:`` fields are added to every scene by the runners. Scenes are
    re-indexed 0, 1, ... in the order returned.

    Examples
    --------
    >>> from sim.scenario import SceneSpec, place_source, register_scene_generator
    >>> @register_scene_generator("ring_demo", description="a talker ahead, one behind")
    ... def ring_demo(scenario, distance_m=1.0):
    ...     t = place_source(scenario, "target", "target", 90.0, distance_m=distance_m)
    ...     i = place_source(scenario, "other", "interferer", 270.0, distance_m=distance_m)
    ...     return [SceneSpec(0, "ring", (t, i))]
    """
    def deco(fn):
        add_generator(SceneGenerator(name, fn, description))
        return fn
    return deco


def default_generator(sc) -> str:
    """The generator of a scenario without ``scene_generator:``: ``montecarlo`` with a
    ``montecarlo`` section, ``grid`` with a ``study`` section, else ``sources``."""
    if getattr(sc, "montecarlo", None) is not None:
        return "montecarlo"
    return "grid" if getattr(sc, "study", None) is not None else "sources"
