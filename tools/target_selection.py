"""How often each target selection steers at the right talker: ``selected_role`` shares.

``python tools/target_selection.py SCENARIO [--quick] [--interferer-level-db D]
[--scenes K ...] [--stride K] [--out FILE]`` localises every scene of the static study's grid as
``study.looks: estimated`` does (:func:`sim.evaluate.looks.estimated_looks`: the
first ``study.look_duration_s`` of the scene's mixture, the count estimated from
the votes, and for ``wake`` the target's wake segment) and applies every policy of
:data:`sim.localize.selection.POLICIES` to the *same* detections, so the policies are
compared on identical estimates (one localisation per scene instead of one per
policy). Prints, per policy, the share of scenes whose look is on the target, on the
interferer and on no talker (farther than ``ROLE_GATE_DEG``), and writes the per-scene
table (CSV, rewritten after every scene: an interrupted run keeps what it finished;
``--stride K`` visits the grid in the order (index mod K, index)). The beamformers are
not run: this measures the choice, not the gain.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from sim.cli import Parser, run_cli
from sim.evaluate.looks import scene_mixture, selected_role, wake_segment
from sim.evaluate.plan import dry_signals
from sim.evaluate.scene_designs import scene_noise_stds
from sim.geometry import Directions, sphere_grid
from sim.localize.selection import (
    POLICIES,
    choose_look,
    detect_sources,
    oracle_choice,
    selection_name,
)
from sim.scenario import load_scenario
from sim.study import engine


def _parser() -> Parser:
    p = Parser(prog="tools/target_selection.py", description=__doc__.splitlines()[0])
    p.add_argument("scenario", type=Path)
    p.add_argument("--quick", action="store_true", help="the quick study's speech")
    p.add_argument("--interferer-level-db", type=float, default=None,
                   help="override study.interferer_level_db (dB at the source)")
    p.add_argument("--scenes", type=int, nargs="*", default=None, help="scene indices")
    p.add_argument("--out", type=Path, default=Path("target_selection.csv"),
                   help="per-scene table, written after every scene (default "
                   "target_selection.csv)")
    p.add_argument("--stride", type=int, default=1,
                   help="visit the scenes in the order (index mod K, index), so that an "
                   "interrupted run has covered the grid evenly (default 1: in order)")
    return p


def _rows(setup, study, out: Path, stride: int) -> list[dict]:
    plan, head = setup.plan, setup.head
    rirs = engine.study_rirs(setup)
    dry = dry_signals(plan)
    n_avail = len(next(iter(dry.values())))
    n = min(n_avail, int(round(study.look_duration_s * plan.fs)))
    n_wake = min(n_avail, int(round(study.wake_s * plan.fs)))
    stds = scene_noise_stds(plan, dry, rirs, n_avail)
    grid = sphere_grid(setup.scenario.beamformer.grid_step_deg)
    rows = []
    for s in sorted(plan.scenes, key=lambda s: (s.index % stride, s.index)):
        std = None if stds is None else stds.get(s.index)
        given = 1 + len(s.interferers) if study.n_sources == "known" else None
        kw = dict(vote_frame_s=study.look_vote_frame_s)
        det = detect_sources(scene_mixture(s, rirs, dry, n, std, plan.seed), plan.fs, head,
                             study.look_method, grid, n_sources=given, **kw)
        woken = detect_sources(wake_segment(s, rirs, dry, n_wake, std, plan.seed), plan.fs,
                               head, study.look_method, grid, n_sources=1, **kw)
        interferers = Directions.from_degrees(*zip(*s.null_directions_deg))
        for policy in POLICIES:
            look = oracle_choice(det, s.look) if policy == "oracle" else \
                choose_look(policy, det, woken)
            rows.append(dict(scene=s.index, theta_int_deg=s.theta_int_deg,
                             target_azimuth_deg=s.target_azimuth_deg,
                             interferer_azimuth_deg=s.interferer_azimuth_deg,
                             target_selection=selection_name(policy), n_estimated=det.n,
                             error_deg=float(np.rad2deg(s.look.angle_to(look)[0, 0])),
                             selected_role=selected_role(look, s.look, interferers)))
        pd.DataFrame(rows).to_csv(out, index=False, float_format="%.4f")   # kept if stopped
        print(f"scene {s.index}: {det.n} talkers; " + ", ".join(
            f"{r['target_selection']} {r['selected_role']}" for r in rows[-len(POLICIES):]),
            flush=True)
    return rows


def _main(argv=None) -> int:
    args = _parser().parse_args(argv)
    sc = load_scenario(args.scenario)
    if sc.study is None:
        raise ValueError(f"{args.scenario}: needs a 'study' grid")
    if args.interferer_level_db is not None:
        sc = sc.model_copy(update={"study": sc.study.model_copy(
            update={"interferer_level_db": args.interferer_level_db})})
    wanted = None if args.scenes is None else set(args.scenes)
    setup = engine.study_setup(sc, args.quick, None, 1,
                          None if wanted is None else (lambda s: s.index in wanted), None)
    if args.stride < 1:
        raise ValueError(f"--stride must be >= 1, got {args.stride}")
    table = pd.DataFrame(_rows(setup, sc.study, args.out, args.stride))
    shares = (table.groupby("target_selection", sort=False).selected_role
              .value_counts(normalize=True).unstack(fill_value=0.0) * 100.0)
    print(f"{table.scene.nunique()} scenes, interferer "
          f"{sc.study.interferer_level_db - sc.study.target_level_db:+g} dB re the target; "
          f"% of scenes by selected_role:")
    print(shares.round(1).to_string())
    print(f"wrote {args.out}")
    return 0


def main(argv=None) -> int:
    return run_cli(_main, argv, prog="tools/target_selection.py")


if __name__ == "__main__":
    sys.exit(main())
