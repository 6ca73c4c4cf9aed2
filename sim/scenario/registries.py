"""What a scenario may name, registry by registry: :func:`registries_text`.

A scenario names beamformer methods (``beamformer.methods``,
:data:`beamforming.METHODS`), metrics (``metrics``, :data:`sim.metrics.METRICS`),
localisers (``localization.methods``, ``study.look_method``,
``motion.follow_method``, :data:`sim.localize.LOCALIZERS`), a room engine
(``room.engine``, :data:`sim.room.ENGINES`), a scene generator (``scene_generator``,
:data:`sim.scenario.generators.SCENE_GENERATORS`) and a head model (``head.model``,
:data:`sim.head.HEAD_MODELS`); each is checked against its registry when
the scenario loads, after its ``plugins:`` are imported. ``python -m sim.run --list
[SCENARIO]`` prints :func:`registries_text`: every registered name with its description,
and for a scenario the effective parameters of each listed method (the section values
and own entries that replace a method's defaults are marked,
:func:`beamforming.registry.effective_params`).
"""

from __future__ import annotations

from beamforming.registry import METHODS, describe_params
from sim.head.registry import HEAD_MODELS
from sim.localize.registry import LOCALIZERS
from sim.metrics.registry import METRICS, RESERVED
from sim.room.engines import ENGINES
from sim.scenario.generators import SCENE_GENERATORS

__all__ = ["registries_text"]


_KEY = {"mic_directions": "mic_directions_deg"}   # builder option -> head-section key


def _engine_traits(e) -> str:
    traits = ["reflections" if e.reflections else "direct path only"]
    if e.tail:
        traits.append("diffuse tail")
    if e.reflections:
        order = "to the RIR length" if e.default_order is None else e.default_order
        traits.append(f"image order {order}")
    return ", ".join(traits)


def registries_text(scenario=None) -> str:
    """Every registry a scenario names from, one line per entry; with ``scenario`` (a
    loaded :class:`sim.scenario.Scenario`, its plugins imported) also what it uses."""
    lines = ["beamformer methods (beamformer.methods; parameters: each method's own "
             "defaults):"]
    for name, m in METHODS.items():
        kind = m.kind + (", polynomial" if m.is_polynomial else "")
        scene = f"; per scene: {', '.join(m.scene_params)}" if m.scene_params else ""
        lines.append(f"  {name} ({kind}): {m.description}; {describe_params(name)}{scene}")
    lines.append("metrics (metrics):")
    for name, m in METRICS.items():
        unit = f", {m.unit}" if m.unit else ""
        lines.append(f"  {name} ({m.label}{unit}): {m.description}")
    lines += [f"  {name}: speech recognition (the study only)" for name in RESERVED]
    lines.append("localisers (localization.methods, study.look_method, "
                 "motion.follow_method):")
    lines += [f"  {name}: {x.description}" for name, x in LOCALIZERS.items()]
    lines.append("room engines (room.engine):")
    lines += [f"  {name} ({_engine_traits(e)}): {e.description}"
              for name, e in ENGINES.items()]
    lines.append("scene generators (scene_generator; default: montecarlo with a "
                 "montecarlo section, grid with a study section, else sources):")
    lines += [f"  {name} ({g.kind}{', reads ' + g.section if g.section else ''}): "
              f"{g.description}" for name, g in SCENE_GENERATORS.items()]
    lines.append("head models (head.model; own parameters in head.params):")
    lines += [f"  {name}: {h.description}; reads {', '.join(_KEY.get(k, k) for k in h.keys)}"
              + (f"; params {', '.join(f'{p}={v!r}' for p, v in h.params.items())}"
                 if h.params else "") for name, h in HEAD_MODELS.items()]
    if scenario is not None:
        where = scenario.path or scenario.name
        lines.append(f"{where}: the methods' effective parameters (lowest first: the "
                     "method's default, a value written in the beamformer section, the "
                     "method's own entry):")
        lines += [f"  {line}" for line in scenario.beamformer.describe().splitlines()]
        lines.append(f"  metrics: {', '.join(scenario.metrics)}; room engine: "
                     f"{scenario.room.engine}; scene generator: {scenario.generator_name}; "
                     f"head model: {scenario.head.model}")
        if scenario.plugins:
            lines.append(f"  plugins: {', '.join(scenario.plugins)}")
    return "\n".join(lines)
