"""Which frame detection ratio follows a moving target best? The moving study's
``sim.study.follow.FOLLOW_DETECTION_RATIO`` measured on a moving scenario.

``python tools/frame_detection_ratio.py SCENARIO [--quick] [--ratios R ...] [--out FILE]``
renders every scene of a scenario with a ``motion`` section as the moving study does
(:func:`sim.study.motion.moving_images`; with ``study.target_selection: wake`` the
interferers silent for the first ``study.wake_s``), localises each scene's mixture
frame by frame once (:func:`sim.localize.estimate.estimate_doa_frames`,
``motion.follow_method``, ``motion.follow_frame_s`` every ``motion.follow_hop_s``, at most
:data:`sim.localize.selection.MAX_FRAME_PEAKS` peaks), and then, for every candidate
ratio and every policy (``oracle``, identity given, is handed the truth as the study
hands it), keeps the peaks at least that share of the frame's
largest (:func:`sim.localize.selection.frame_detections`), tracks them and chooses the
look (:func:`sim.study.follow.looks_from_frames`). The same estimates serve every ratio
and policy. Scored against the truth after the choice (:func:`sim.study.follow.
follow_errors`), over the frames from ``study.wake_s`` on (the overlapped part the
moving study scores): the share of frames steered at the target (``selected_role``,
within ``ROLE_GATE_DEG``), at the interferer, the median and 90th-percentile look error.
Prints the table and writes it (CSV). The beamformers are not run: this measures the
look, not the gain.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from sim.blas import blas_threads
from sim.cli import Parser, run_cli
from sim.evaluate.plan import dry_signals, run_plan
from sim.localize.estimate import estimate_doa_frames
from sim.localize.selection import MAX_FRAME_PEAKS, POLICIES
from sim.scenario import load_scenario
from sim.scene import build_head, build_room
from sim.study.follow import follow_errors, looks_from_frames
from sim.study.motion import moving_images

#: Candidate ratios measured by default (1.0: the frame's strongest peak alone).
RATIOS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)


def _parser() -> Parser:
    p = Parser(prog="tools/frame_detection_ratio.py", description=__doc__.splitlines()[0])
    p.add_argument("scenario", type=Path, help="YAML scenario with a 'motion' section")
    p.add_argument("--quick", action="store_true", help="the quick study's speech")
    p.add_argument("--ratios", type=float, nargs="+", default=list(RATIOS),
                   help="candidate ratios in (0, 1] (default: 0.3 .. 1.0 in steps of 0.1)")
    p.add_argument("--out", type=Path, default=Path("frame_detection_ratio.csv"),
                   help="the table (default frame_detection_ratio.csv)")
    return p


def scene_estimates(scenario, quick: bool):
    """Per scene: (scene, pose times, true target directions, the interferers' truth,
    the framewise estimates of its mixture)."""
    mo, study = scenario.motion, scenario.study
    plan = run_plan(scenario, quick, None, None)
    head = build_head(scenario)
    room = build_room(scenario, head)
    dry = dry_signals(plan)
    n = len(next(iter(dry.values())))
    images = moving_images(scenario, plan, head, room, dry, n, False)
    start = int(round(study.wake_s * plan.fs)) if study.target_selection == "wake" else 0
    out = []
    with blas_threads(1):
        for s in plan.scenes:
            sch = images.schedules[(s.target, s.target_position)]
            dirs, _ = sch.directions(s.target)
            iimg = np.array(sum(images.moving[src] for src in s.interferers), copy=True)
            iimg[..., :start] = 0.0                  # the interferers start after the wake
            mix = images.moving[(s.target, s.target_position)] + iimg
            est = estimate_doa_frames(mix, plan.fs, head, MAX_FRAME_PEAKS, mo.follow_method,
                                      None, frame_s=mo.follow_frame_s, hop_s=mo.follow_hop_s)
            others = [(images.schedules[src].times_s,
                       images.schedules[src].directions(src[0])[0]) for src in s.interferers]
            out.append((s, sch.times_s, dirs, others, est))
            print(f"scene {s.index}: {len(est.times_s)} frames", flush=True)
    return out


def ratio_table(scenes, ratios, frame_s: float, wake_s: float) -> pd.DataFrame:
    """One row per (policy, ratio): the shares of the frames from ``wake_s`` on steered
    at the target and at an interferer (%), the median and 90th-percentile look error
    (deg), over all scenes."""
    rows = []
    for policy in POLICIES:
        for ratio in ratios:
            errs = []
            for s, pose_t, dirs, others, est in scenes:
                f = looks_from_frames(est, pose_t, policy, est.method, frame_s,
                                      wake_s=wake_s, ratio=ratio,
                                      truth=dirs if policy == "oracle" else None)
                e = follow_errors(f, pose_t, dirs, others)
                errs.append(e[e.time_s >= wake_s])
            e = pd.concat(errs, ignore_index=True)
            rows.append(dict(target_selection=policy, ratio=ratio, frames=len(e),
                             target_pct=100.0 * float((e.selected_role == "target").mean()),
                             interferer_pct=100.0 * float(
                                 (e.selected_role == "interferer").mean()),
                             median_error_deg=float(e.error_deg.median()),
                             p90_error_deg=float(e.error_deg.quantile(0.9))))
    return pd.DataFrame(rows)


def best_ratio(table: pd.DataFrame, policy: str) -> float:
    """The ratio with the largest share of frames on the target for ``policy`` (ties:
    the smaller median error, then the smaller ratio)."""
    t = table[table.target_selection == policy]
    t = t.sort_values(["target_pct", "median_error_deg", "ratio"],
                      ascending=[False, True, True], kind="stable")
    return float(t.ratio.iloc[0])


def _main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if any(not 0.0 < r <= 1.0 for r in args.ratios):
        raise ValueError(f"--ratios must lie in (0, 1], got {args.ratios}")
    sc = load_scenario(args.scenario)
    if sc.motion is None or sc.study is None:
        raise ValueError(f"{args.scenario}: needs a 'study' grid and a 'motion' section")
    scenes = scene_estimates(sc, args.quick)
    table = ratio_table(scenes, args.ratios, sc.motion.follow_frame_s, sc.study.wake_s)
    table.to_csv(args.out, index=False, float_format="%.4f")
    print(f"{len(scenes)} scenes, frames from {sc.study.wake_s:g} s on:")
    print(table.round(2).to_string(index=False))
    for policy in POLICIES:
        print(f"best ratio for {policy}: {best_ratio(table, policy):g}")
    print(f"wrote {args.out}")
    return 0


def main(argv=None) -> int:
    return run_cli(_main, argv, prog="tools/frame_detection_ratio.py")


if __name__ == "__main__":
    sys.exit(main())
