"""The streaming follower against the offline ``follow_estimate`` study, scene by scene.

    PYTHONPATH=. python tools/stream_follow.py [--scenario scenarios/turning_head_estimated.yaml]
        [--method rlsfip_2d] [--quick] [--out out/stream_follow.csv]

Both steer the same polynomial design (``rlsfip_2d`` by default) on the same moving
scenes (the head turns 60 deg while the talkers stay): the offline study
(``sim.study.motion``, steering ``follow_estimate``) localises the whole mixture in
frames, tracks it and holds the track nearest the *true* target (its identity is given);
the stream (``sim.stream.StreamBeamformer(follow=True)``) localises the last 128 ms every
128 ms, tracks causally and chooses its talker by ``--target-selection`` (``loudest`` by
default), without the truth. Both are scored alike: fwSegSNR of the output against the
target's image through the same steered beamformer (the stream's looks are replayed on
the target and interferer images separately, so output = target part + interferer part
exactly). Prints per-scene fwSegSNR of both, the paired mean difference with its 95 %
t interval over scenes, and writes the table.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from sim.metrics import fwsegsnr
from sim.stats import mean_interval
from sim.stream import StreamBeamformer


def _scenario(path: str, method: str):
    from sim.scenario import parse_scenario

    data = yaml.safe_load(Path(path).read_text())
    data["beamformer"]["methods"] = [method]
    data["motion"]["steering"] = ["follow_estimate"]
    # the offline side is the one given the identity (the track nearest the true
    # target), as the table labels it; the default wake would silence the interferer
    # for the first second and score from there, unlike the stream's scores
    data.setdefault("study", {})["target_selection"] = "oracle"
    return parse_scenario(data, base_dir=Path(path).parent, source=path)


def stream_scene(head, fs, method, target_image, interferer_image, block, selection):
    """The stream's output on the mixture, replayed on the target and interferer images:
    ``(target part, output, looks)``."""
    master = StreamBeamformer(head, fs, method, follow=True, block_size=block,
                              target_selection=selection)
    parts = [StreamBeamformer(head, fs, method, look=master.look, block_size=block)
             for _ in range(2)]
    n = target_image.shape[1]
    pad = -n % block
    t = np.pad(target_image, ((0, 0), (0, pad)))
    i = np.pad(interferer_image, ((0, 0), (0, pad)))
    outs = [[], []]
    for k in range(t.shape[1] // block):
        sl = slice(k * block, (k + 1) * block)
        n_looks = len(master.looks)
        master.process(t[:, sl] + i[:, sl])
        for p, x, o in zip(parts, (t, i), outs):
            o.append(p.process(x[:, sl]))
        if len(master.looks) > n_looks:            # the master turns from the next block
            for p in parts:
                p.steer(master._pending[0])
    yt, yi = (np.concatenate(o)[:n] for o in outs)
    return yt, yt + yi, master.looks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="scenarios/turning_head_estimated.yaml")
    ap.add_argument("--method", default="rlsfip_2d")
    ap.add_argument("--target-selection", default="loudest")
    ap.add_argument("--block", type=int, default=256)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="out/stream_follow.csv")
    args = ap.parse_args()

    from sim.evaluate.plan import dry_signals, run_plan
    from sim.scene import build_head, build_room
    from sim.study.motion import moving_images, run_motion_study

    sc = _scenario(args.scenario, args.method)
    offline = run_motion_study(sc, quick=args.quick, progress=False)
    from sim.evaluate.plan import column

    col = column(args.method, "fwsegsnr")
    off = offline.scenes[offline.scenes["steering"] == "follow_estimate"].reset_index(
        drop=True)
    plan = run_plan(sc, args.quick)
    head = build_head(sc)
    room = build_room(sc, head)
    dry = dry_signals(plan)
    n = len(next(iter(dry.values())))
    images = moving_images(sc, plan, head, room, dry, n, progress=False)
    rows = []
    for k, s in enumerate(plan.scenes):
        timg = images.moving[(s.target, s.target_position)]
        iimg = sum(images.moving[src] for src in s.interferers)
        ref, y, looks = stream_scene(head, plan.fs, args.method, timg, iimg, args.block,
                                     args.target_selection)
        rows.append({"target_azimuth_deg": s.target_azimuth_deg,
                     "interferer_azimuth_deg": s.interferer_azimuth_deg,
                     "theta_int_deg": s.theta_int_deg,
                     "offline_follow_estimate_db": float(off.loc[k, col]),
                     "stream_db": fwsegsnr(ref, y, plan.fs), "looks": len(looks)})
    df = pd.DataFrame(rows)
    df["difference_db"] = df["stream_db"] - df["offline_follow_estimate_db"]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out, index=False, float_format="%.3f")
    print(df.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    iv = mean_interval(df["difference_db"].to_numpy())
    print(f"\nstream ({args.target_selection}, no truth) minus offline follow_estimate "
          f"(identity given), {len(df)} scenes: {iv.estimate:+.2f} dB, 95 % interval over "
          f"scenes [{iv.low:+.2f}, {iv.high:+.2f}]; stream mean {df['stream_db'].mean():.2f}"
          f" dB, offline {df['offline_follow_estimate_db'].mean():.2f} dB")


if __name__ == "__main__":
    main()
