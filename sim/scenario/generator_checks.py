"""The ``scene_generator:`` section and its checks against the other sections.

``scene_generator: NAME`` or ``{name: NAME, params: {...}}`` selects a generator of
:data:`sim.scenario.generators.SCENE_GENERATORS`. :func:`generator_problems` checks it
against the sections before any scene is made (the section the generator reads, the
``sources`` and ``noise:`` names beside its own); :func:`generated_problems` runs a
plugin's generator once and checks what it returned.
"""

from __future__ import annotations

from typing import Any

from pydantic import Field

from sim.limits import CLEARANCE_M, within
from sim.scenario.draws import drawn_names  # (registers the generator 'montecarlo')
from sim.scenario.errors import short
from sim.scenario.fields import Section
from sim.scenario.generators import SCENE_GENERATORS

__all__ = ["SceneGeneratorConfig", "GRID_FIELDS", "generator_problems",
           "generated_problems"]

#: The ``study`` fields that only the ``grid`` generator reads.
GRID_FIELDS = ("target_azimuths_deg", "target_theta_deg", "target_distance_m",
               "interferer_azimuths_deg", "interferer_theta_deg",
               "interferer_horizontal_distance_m", "target_level_db", "interferer_level_db",
               "source_directivity")
#: The generators whose scenes are checked by the scenario's own fields.
BUILTIN_SCENES = ("grid", "sources")


class SceneGeneratorConfig(Section):
    """``scene_generator``: a registered generator's name and its keyword parameters."""

    name: str = Field(min_length=1)
    params: dict[str, Any] = Field(default_factory=dict)


def generator_problems(sc) -> list:
    """Problems ``[(location, message)]`` of the scenario's generator against its
    sections (empty when the generator can run)."""
    name = sc.generator_name
    gen = SCENE_GENERATORS.get(name)
    if gen is None:
        return [(("scene_generator", "name"), f"unknown scene generator {short(name)}; pass "
                 f"one of {', '.join(SCENE_GENERATORS)} (or register your own in a plugin, "
                 "see 'plugins')")]
    problems = []
    if gen.section is not None and getattr(sc, gen.section) is None:
        return [(("scene_generator", "name"), f"generator {name!r} reads the "
                 f"'{gen.section}' section: add it")]
    if name != "montecarlo" and sc.montecarlo is not None:
        problems.append((("montecarlo",), f"is read by the 'montecarlo' generator only, not "
                         f"by {name!r}; remove it or the scene_generator"))
    if name in BUILTIN_SCENES and sc.scene_generator is not None \
            and sc.scene_generator.params:
        problems.append((("scene_generator", "params"), f"generator {name!r} takes no "
                         "params (it reads the scenario's own sections); remove them"))
    grid_set = [f for f in GRID_FIELDS if sc.study is not None
                and f in sc.study.model_fields_set]
    if name != "grid" and grid_set:
        problems.append((("study", grid_set[0]), f"is read by the 'grid' generator only, "
                         f"not by {name!r}; remove {', '.join(grid_set)} (or use "
                         "scene_generator: grid)"))
    if name not in (*BUILTIN_SCENES, "montecarlo") and sc.sources:
        problems.append((("sources",), f"generator {name!r} places every talker; pass "
                         "fixed ones through its params, or remove 'sources'"))
    if name == "montecarlo" and sc.montecarlo is not None:
        problems += _beside_draws(sc)
    return problems


def _beside_draws(sc) -> list:
    """Fixed sources and noise fields beside the ``montecarlo`` draws: head-relative
    interferers whose names are not drawn ones."""
    drawn = set(drawn_names(sc.montecarlo))
    problems = []
    for i, s in enumerate(sc.sources):
        if s.role != "interferer":
            problems.append((("sources", i, "role"), "beside the montecarlo draws a source "
                             "is a fixed extra interferer (the draws place the target); "
                             "pass role: interferer"))
        if s.position_m is not None:
            problems.append((("sources", i, "position_m"), "the montecarlo room and head "
                             "position are drawn: place a fixed source head-relative "
                             "(azimuth_deg, theta_deg, distance_m) instead"))
        elif within(s.distance_m, sc.head.radius_m + CLEARANCE_M):
            problems.append((("sources", i, "distance_m"), f"source {s.name!r} is inside "
                             f"the head: {s.distance_m:g} m <= head radius "
                             f"{sc.head.radius_m:g} m + {CLEARANCE_M:g} m"))
        if s.name in drawn:
            problems.append((("sources", i, "name"), f"{s.name!r} is a name the draws "
                             "give their own sources; pick another"))
    problems += [(("noise", i, "name"), f"{f.name!r} is a name the draws give their own "
                  "sources; pick another") for i, f in enumerate(sc.noise) if f.name in drawn]
    return problems


def generated_problems(sc) -> list:
    """A generator of scenes other than ``grid`` run once on the scenario: what it
    raised or returned wrong, and, under a ``study``, one target and at least one
    interferer in every scene; ``noise:`` names apart from the scenes' sources."""
    name = sc.generator_name
    if name == "grid" or SCENE_GENERATORS[name].kind != "scenes":
        return []
    try:
        scenes = sc.scenes()
    except Exception as exc:  # noqa: BLE001 -- a plugin's failure, reported in one line
        cause = str(exc).splitlines()[0] if str(exc) else ""
        return [(("scene_generator",), f"generator {name!r} failed: {type(exc).__name__}: "
                 f"{cause}")]
    problems = []
    for s in scenes:
        if sc.study is not None and (len(s.targets) != 1 or not s.interferers):
            problems.append((("scene_generator",), f"scene {s.index} ({s.label!r}) has "
                             f"{len(s.targets)} targets and {len(s.interferers)} "
                             "interferers; the study scores one target against at least "
                             "one interferer per scene"))
            break
    if name in BUILTIN_SCENES:          # ('sources' names are checked with the noise)
        return problems
    noise = {f.name for f in sc.noise}
    clash = sorted({n for s in scenes for n in s.names} & noise)
    if clash:
        problems.append((("noise",), f"noise field names {clash} are names of the "
                         f"generator's sources; pick others"))
    return problems
