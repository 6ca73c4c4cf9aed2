"""The scene generator ``montecarlo``: trial ``i`` of a ``montecarlo`` scenario drawn
from (seed, i) alone (:mod:`sim.scenario.generators`, kind ``trials``; ``sim.batch``
runs the trials).

Each parameter has its own stream ``np.random.SeedSequence([seed, i, crc32(name)])``, so
a trial's scene does not depend on the number of workers, the order in which trials run,
or on how many trials the batch has. The scenario's ``sources`` (head-relative fixed
interferers) and ``noise:`` fields are added to every trial as they are.
"""

from __future__ import annotations

import zlib

import numpy as np

from sim.geometry import Directions
from sim.room.engines import ENGINES
from sim.scenario.fields import derive_seed
from sim.scenario.generators import SceneGenerator, add_generator
from sim.scenario.montecarlo import sample_param

__all__ = ["mc_seed", "trial_params", "trial_dict", "look_of", "montecarlo_of",
           "drawn_names"]


def montecarlo_of(scenario):
    """The ``montecarlo`` section of a scenario (a ValueError without one)."""
    mc = getattr(scenario, "montecarlo", None)
    if mc is None:
        raise ValueError(f"scenario {scenario.name!r} has no 'montecarlo' section")
    return mc


def mc_seed(scenario) -> int:
    """The Monte-Carlo master seed: ``montecarlo.seed`` or the scenario seed."""
    mc = montecarlo_of(scenario)
    return int(mc.seed if mc.seed is not None else scenario.seed)


def _rng(seed: int, i: int, name: str) -> np.random.Generator:
    """The stream of one parameter of trial ``i``: SeedSequence([seed, i, crc32(name)])."""
    return np.random.default_rng(np.random.SeedSequence(
        [int(seed) & 0xFFFFFFFF, int(i), zlib.crc32(name.encode())]))


def _snap(az: float, th: float, step: float | None) -> tuple[float, float]:
    if step is None:
        return float(az % 360.0), float(th)
    a = (round(az / step) * step) % 360.0
    t = min(max(round(th / step) * step, 0.0), 180.0)
    return float(round(a, 9) % 360.0), float(round(t, 9))


def trial_params(scenario, i: int) -> dict:
    """The parameters of trial ``i`` (plain JSON types), from (seed, i) alone.

    Keys: ``trial``, ``seed`` (the trial's own seed: room tail), ``room_dimensions_m``,
    ``t60_s`` (None when the room is anechoic), ``head_position_m``, ``target``
    (``azimuth_deg``, ``theta_deg`` -- snapped to the look grid --, the drawn
    ``azimuth_drawn_deg`` / ``theta_drawn_deg``, ``distance_m``, ``level_db``),
    ``interferers`` (list of ``azimuth_deg, theta_deg, distance_m, level_db``),
    ``n_interferers``, ``max_elevation_deg`` (largest ``|theta - 90|`` of an
    interferer) and ``elevated`` (it exceeds ``elevated_threshold_deg``).
    """

    mc = montecarlo_of(scenario)
    seed = mc_seed(scenario)
    i = int(i)

    def draw(name, v):
        return sample_param(v, _rng(seed, i, name))

    base = scenario.room
    dims_cfg = mc.room.dimensions_m or base.dimensions_m
    dims = [draw(f"room.dimensions_m[{k}]", v) for k, v in enumerate(dims_cfg)]
    if mc.room.head_position_frac is not None:
        frac = [draw(f"room.head_position_frac[{k}]", v)
                for k, v in enumerate(mc.room.head_position_frac)]
    else:
        frac = [p / L for p, L in zip(scenario.head.position_m, base.dimensions_m)]
    head = [f * L for f, L in zip(frac, dims)]
    t60 = None
    if ENGINES[base.engine].reflections or base.t60_s is not None or mc.room.t60_s is not None:
        t60_cfg = mc.room.t60_s if mc.room.t60_s is not None else base.t60_s
        t60 = None if t60_cfg is None else draw("room.t60_s", t60_cfg)
    t = mc.target
    az_d, th_d = draw("target.azimuth_deg", t.azimuth_deg), draw("target.theta_deg", t.theta_deg)
    az, th = _snap(az_d, th_d, mc.look_step_deg)
    target = {"azimuth_deg": az, "theta_deg": th, "azimuth_drawn_deg": az_d,
              "theta_drawn_deg": th_d, "distance_m": draw("target.distance_m", t.distance_m),
              "level_db": draw("target.level_db", t.level_db)}
    it = mc.interferers
    n = int(round(draw("interferers.count", it.count)))
    interferers = []
    for k in range(n):
        interferers.append({
            "azimuth_deg": draw(f"interferers[{k}].azimuth_deg", it.azimuth_deg) % 360.0,
            "theta_deg": draw(f"interferers[{k}].theta_deg", it.theta_deg),
            "distance_m": draw(f"interferers[{k}].distance_m", it.distance_m),
            "level_db": draw(f"interferers[{k}].level_db", it.level_db)})
    max_el = max((abs(x["theta_deg"] - 90.0) for x in interferers), default=0.0)
    if mc.directivity is not None:      # drawn only when asked: other trials unchanged
        for name, src in [("target", target)] + [(f"interferers[{k}]", x)
                                                 for k, x in enumerate(interferers)]:
            src["directivity"] = _draw_directivity(mc.directivity, seed, i, name, draw)

    return {"trial": i, "seed": derive_seed(seed, "trial", i), "room_dimensions_m": dims,
            "t60_s": t60, "head_position_m": head, "target": target,
            "interferers": interferers, "n_interferers": n,
            "max_elevation_deg": float(max_el),
            "elevated": bool(max_el > mc.elevated_threshold_deg)}


def _draw_directivity(cfg, seed: int, i: int, name: str, draw) -> dict:
    """A source's pattern (equally likely among ``cfg.patterns``), its facing error
    (deg) and the direction of that error around the source -> head axis (deg)."""
    k = int(_rng(seed, i, f"{name}.directivity.pattern").integers(len(cfg.patterns)))
    return {"pattern": cfg.patterns[k],
            "facing_error_deg": draw(f"{name}.directivity.facing_error_deg",
                                     cfg.facing_error_deg),
            "facing_roll_deg": float(_rng(seed, i, f"{name}.directivity.roll").uniform(0, 360))}


def _facing(d: dict, source, head) -> list | str:
    """``facing`` of a drawn directivity: 'head', or the source -> head direction turned
    by ``facing_error_deg`` towards the direction ``facing_roll_deg`` around it, as
    [azimuth_deg, theta_deg] in the room frame."""
    if d["facing_error_deg"] == 0.0:
        return "head"
    axis = np.asarray(head, float) - np.asarray(source, float)
    axis /= np.linalg.norm(axis)
    ref = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(axis, ref)
    u /= np.linalg.norm(u)
    w = np.cross(axis, u)
    e, r = np.radians(d["facing_error_deg"]), np.radians(d["facing_roll_deg"])
    f = np.cos(e) * axis + np.sin(e) * (np.cos(r) * u + np.sin(r) * w)
    dirs = Directions.from_vectors(f[None])
    return [float(dirs.azimuth_deg[0]), float(dirs.theta_deg[0])]


def drawn_names(mc) -> list[str]:
    """The names of the sources a ``montecarlo`` section may draw: ``target`` and
    ``interferer1`` .. ``interferer<max count>``."""
    return ["target"] + [f"interferer{k + 1}" for k in range(mc.interferers.max_count)]


def trial_dict(scenario, params: dict) -> dict:
    """The single-scene scenario of one trial, as a dict
    (:func:`sim.batch.draws.trial_scenario` validates it: every check of
    :mod:`sim.scenario` runs again).

    Sources are named ``target`` and ``interferer1``, ``interferer2``, ..., followed by
    the scenario's own ``sources`` (fixed, head-relative); the head sits at
    ``params["head_position_m"]`` of a shoebox of ``room_dimensions_m``.
    """

    d = scenario.model_dump(mode="python")
    d.pop("montecarlo", None)
    d.pop("scene_generator", None)
    fixed = d.get("sources") or []
    d["seed"] = int(params["seed"])
    room = d["room"]
    room["dimensions_m"] = [float(x) for x in params["room_dimensions_m"]]
    room["mesh"] = None
    if params["t60_s"] is not None:
        room["t60_s"], room["absorption"] = float(params["t60_s"]), None
    d["head"]["position_m"] = [float(x) for x in params["head_position_m"]]
    t = params["target"]
    srcs = [{"name": "target", "role": "target", "azimuth_deg": t["azimuth_deg"],
             "theta_deg": t["theta_deg"], "distance_m": t["distance_m"],
             "level_db": t["level_db"]}]
    for k, x in enumerate(params["interferers"]):
        srcs.append({"name": f"interferer{k + 1}", "role": "interferer",
                     "azimuth_deg": x["azimuth_deg"], "theta_deg": x["theta_deg"],
                     "distance_m": x["distance_m"], "level_db": x["level_db"]})
    drawn = [t] + list(params["interferers"])
    if any("directivity" in x for x in drawn):
        head = np.asarray(params["head_position_m"], float)
        rot = scenario.head.rotation
        for src, x in zip(srcs, drawn):
            v = Directions.from_degrees(x["azimuth_deg"], x["theta_deg"]).vectors[0]
            pos = head + rot @ (v * x["distance_m"])
            dd = x["directivity"]
            src["directivity"] = {"pattern": dd["pattern"], "facing": _facing(dd, pos, head)}
    d["sources"] = srcs + list(fixed)
    d["study"] = None
    return d


def look_of(params: dict) -> tuple[float, float]:
    """(azimuth_deg, theta_deg) of the trial's look direction (= its target direction)."""
    return float(params["target"]["azimuth_deg"]), float(params["target"]["theta_deg"])



add_generator(SceneGenerator(
    "montecarlo", trial_params, kind="trials", trial_scenario=trial_dict,
    section="montecarlo",
    description="random scenes drawn trial by trial (montecarlo section; sim.batch): a "
                "target, 0..n interferers, room, T60 and head position from distributions"))
