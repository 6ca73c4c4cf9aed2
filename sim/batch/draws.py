"""The batch's trials through the scenario's scene generator (kind ``trials``,
:mod:`sim.scenario.generators`; the built-in ``montecarlo`` is
:mod:`sim.scenario.draws`): the parameters of trial ``i`` and its validated one-scene
scenario."""

from __future__ import annotations

from sim.scenario import SCENE_GENERATORS, parse_scenario
from sim.scenario.draws import look_of, mc_seed, montecarlo_of

__all__ = ["mc_seed", "trial_params", "trial_scenario", "look_of", "montecarlo_of",
           "trials_generator"]


def trials_generator(scenario):
    """The scenario's generator of kind ``trials`` (a ValueError naming
    ``scene_generator`` for a generator of scenes)."""
    montecarlo_of(scenario)
    gen = SCENE_GENERATORS[scenario.generator_name]
    if gen.kind != "trials":
        raise ValueError(f"scene_generator: {gen.name!r} makes a list of scenes (run it "
                         "with python -m sim.run); sim.batch draws trials: use montecarlo")
    return gen


def trial_params(scenario, i: int) -> dict:
    """The parameters of trial ``i`` (plain JSON types), from (seed, i) alone
    (:func:`sim.scenario.draws.trial_params` for ``montecarlo``)."""
    return trials_generator(scenario).function(scenario, int(i))


def trial_scenario(scenario, params: dict):
    """The concrete, fully validated single-scene :class:`sim.scenario.Scenario` of one
    trial: every check of :mod:`sim.scenario` (head and sources inside the room, T60
    reachable ...) runs again on it."""
    d = trials_generator(scenario).trial_scenario(scenario, params)
    return parse_scenario(d, source=f"{scenario.name}[trial {params['trial']}]")
