"""Geometry and material checks of a whole scenario, run at load time.

Every scene a scenario can produce is checked before any acoustic work: the head clear
of the walls, every source outside the head and inside the room (the shoebox margin or
the mesh), the speech material present; for a ``montecarlo`` section the worst case of
every trial it can draw.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from sim.limits import CLEARANCE_M, MIN_ABSORPTION, SOURCE_WALL_MARGIN_M, short_of, within
from sim.room.engines import ENGINES
from sim.scenario.fields import SABINE, load_mesh, shoebox_volume_area, speech_problem
from sim.scenario.montecarlo import param_support

__all__ = ["scene_problems", "montecarlo_problems", "mesh_inside"]


def scene_problems(sc) -> list:
    """Problems ``[(location, message)]`` of the scenes of scenario ``sc`` (geometry and
    speech), empty when every scene can be rendered."""
    problems = []
    # --- fs --------------------------------------------------------------
    # (fs > 0 is a field constraint.) A SOFA head's own fs is checked by SofaHead.
    # --- geometry ----------------------------------------------------------
    head = np.asarray(sc.head.position_m)
    r = sc.head.radius_m
    dims = sc.room.dimensions_m
    if dims is not None:
        for i, (axis, p, length) in enumerate(zip("xyz", head, dims)):
            if short_of(p, r + CLEARANCE_M) or short_of(length - p, r + CLEARANCE_M):
                problems.append((("head", "position_m", i), (
                    f"head centre {axis} = {p:g} m must be at least the head radius "
                    f"{r:g} m + {CLEARANCE_M:g} m from the walls (room {axis} range "
                    f"0..{length:g} m)")))
    elif sc.room.mesh is not None:
        problems += mesh_inside(sc.room.mesh, head[None], [("head", "position_m")])
    seen_msgs = set()
    for scene in sc._expand():
        for src, loc in zip(scene.sources, scene._locs):
            msgs = []
            if within(src.distance_m, r + CLEARANCE_M):
                msgs.append((loc, f"source {src.name!r} is inside the head: "
                             f"{src.distance_m:.3g} m from the head centre <= head radius "
                             f"{r:g} m + {CLEARANCE_M:g} m"))
            if dims is not None:
                for i, (axis, p, length) in enumerate(zip("xyz", src.position_m, dims)):
                    m = SOURCE_WALL_MARGIN_M
                    if short_of(p, m) or short_of(length - p, m):
                        msgs.append((loc, (
                            f"source {src.name!r} at {axis} = {p:.3g} m is outside the "
                            f"room (must lie in [{m:g}, {length - m:g}] m, "
                            f"{m:g} m from the walls)")))
            for item in msgs:
                if item not in seen_msgs:
                    seen_msgs.add(item)
                    problems.append(item)
        if sc.room.mesh is not None and dims is None:
            for item in mesh_inside(sc.room.mesh,
                                     np.array([s.position_m for s in scene.sources]),
                                     scene._locs):
                if item not in seen_msgs:
                    seen_msgs.add(item)
                    problems.append(item)
    # --- speech ----------------------------------------------------------
    specs: dict[str, list[tuple]] = {}
    drawn = sc.study is not None or sc.montecarlo is not None
    if drawn or any(s.speech is None and s.role == "target" for s in sc.sources):
        specs.setdefault(sc.speech.target, []).append(("speech", "target"))
    if drawn or any(s.speech is None and s.role == "interferer" for s in sc.sources):
        specs.setdefault(sc.speech.interferer, []).append(("speech", "interferer"))
    for i, s in enumerate(sc.sources):
        if s.speech is not None:
            specs.setdefault(s.speech, []).append(("sources", i, "speech"))
    for spec, locs in specs.items():
        msg = speech_problem(spec)
        if msg:
            problems += [(loc, msg) for loc in locs]
    return problems



def montecarlo_problems(sc) -> list:
    """Worst-case geometry / T60 checks of the montecarlo section against the room.

    Conservative: every source may point along any room axis at its largest distance
    (only the vertical reach uses the polar-angle range, when the head is upright), so
    every trial the section can draw is valid.
    """
    mc = sc.montecarlo
    base = ("montecarlo",)
    problems = []
    if sc.study is not None:
        problems.append((base, "cannot be combined with a 'study' grid"))
    if sc.room.dimensions_m is None:
        problems.append((("room", "dimensions_m"), "the montecarlo section needs a shoebox "
                         "room (dimensions_m), not a mesh"))
    if problems:
        return problems
    dims = mc.room.dimensions_m or sc.room.dimensions_m
    d_lo = [param_support(x)[0] for x in dims]
    d_hi = [param_support(x)[1] for x in dims]
    if mc.room.head_position_frac is not None:
        fr = [param_support(x) for x in mc.room.head_position_frac]
    else:
        fr = [(p / L, p / L) for p, L in zip(sc.head.position_m, sc.room.dimensions_m)]
    r = sc.head.radius_m
    # largest source distance and vertical reach
    srcs = [mc.target] + ([mc.interferers] if mc.interferers.max_count > 0 else [])
    # the fixed head-relative sources beside the draws (their placement is checked by
    # sim.scenario.generator_checks): in every trial, at their own distance and angle
    srcs += [SimpleNamespace(distance_m=s.distance_m,
                             theta_deg=90.0 if s.theta_deg is None else s.theta_deg)
             for s in sc.sources if s.position_m is None]
    d_max = max(param_support(s.distance_m)[1] for s in srcs)
    for s, name in ((mc.target, "target"), (mc.interferers, "interferers")):
        lo = param_support(s.distance_m)[0]
        if within(lo, r + CLEARANCE_M):
            problems.append((base + (name, "distance_m"), (
                f"a {name} distance of {lo:g} m would be inside the head (must be > head "
                f"radius {r:g} m + {CLEARANCE_M:g} m)")))
    upright = np.allclose(sc.head.rotation, np.eye(3))
    if upright:
        up = max(d * max(math.cos(math.radians(param_support(s.theta_deg)[0])), 0.0)
                 for s in srcs for d in [param_support(s.distance_m)[1]])
        down = max(d * max(-math.cos(math.radians(param_support(s.theta_deg)[1])), 0.0)
                   for s in srcs for d in [param_support(s.distance_m)[1]])
        reach = [(d_max, d_max), (d_max, d_max), (down, up)]
    else:
        reach = [(d_max, d_max)] * 3
    where = (base + ("room", "dimensions_m") if mc.room.dimensions_m is not None
             else ("room", "dimensions_m"))
    m = SOURCE_WALL_MARGIN_M
    for i, axis in enumerate("xyz"):
        low_gap = fr[i][0] * d_lo[i]              # head coordinate, smallest
        high_gap = (1.0 - fr[i][1]) * d_lo[i]     # distance to the far wall, smallest
        need_lo = max(reach[i][0] + m, r + CLEARANCE_M)
        need_hi = max(reach[i][1] + m, r + CLEARANCE_M)
        if short_of(low_gap, need_lo) or short_of(high_gap, need_hi):
            problems.append((where + (i,), (
                f"room {axis} extent {d_lo[i]:g} m (smallest) is too small: the head sits "
                f"{low_gap:.3g} m / {high_gap:.3g} m from the walls (worst case) but sources "
                f"reach up to {max(reach[i]):.3g} m from it along {axis} (+ {m:g} m wall "
                "margin)")))
    if ENGINES[sc.room.engine].reflections:
        t60 = mc.room.t60_s if mc.room.t60_s is not None else sc.room.t60_s
        if t60 is None:
            problems.append((base + ("room", "t60_s"), "random rooms need a T60 (here or in "
                             "room.t60_s); per-wall absorption is not drawn"))
        else:
            t_lo, t_hi = param_support(t60)
            v_lo, s_lo, _ = shoebox_volume_area(d_lo)
            v_hi, s_hi, _ = shoebox_volume_area(d_hi)
            a_min = SABINE * v_lo / (s_lo * t_hi)
            a_max = SABINE * v_hi / (s_hi * t_lo)
            if a_min < MIN_ABSORPTION or a_max > 1.0:
                tw = (base + ("room", "t60_s")) if mc.room.t60_s is not None else ("room", "t60_s")
                problems.append((tw, (
                    f"T60 {t_lo:g}..{t_hi:g} s is not reachable in every drawn room: Sabine "
                    f"needs mean absorption {a_min:.3g}..{a_max:.3g} (must lie in "
                    f"[{MIN_ABSORPTION:g}, 1])")))
    return problems

def mesh_inside(mesh_path, points, locs) -> list:
    try:
        m = load_mesh(mesh_path)
        lo, hi = m.bounds
    except Exception as exc:  # noqa: BLE001
        return [(("room", "mesh"), str(exc))]
    out = []
    try:
        inside = m.contains(points) if m.is_watertight else None
    except Exception:  # noqa: BLE001 -- ray backend missing: bounding box only
        inside = None
    for p, loc, k in zip(points, locs, range(len(points))):
        ok = bool(np.all(p >= lo) and np.all(p <= hi)) and (inside is None or bool(inside[k]))
        if not ok:
            out.append((loc, f"position {np.round(p, 3).tolist()} m lies outside the room mesh"))
    return out

