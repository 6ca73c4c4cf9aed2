"""The study with a moving head (and moving sources): a scenario with a ``motion`` section.

For every scene of the study grid, with the target direction known at every moment:

1. the image of every distinct (source, position) is rendered along its pose schedule
   (:class:`sim.motion.MovingRenderer`: the head's motion plus the source's own path);
2. for each method and steering (:mod:`sim.motion.steering`: ``fixed`` -- the
   design for the target's direction at t = 0; ``bank`` -- designs on a grid of looks
   following the target's head-frame direction, crossfaded; ``polynomial`` -- one
   polynomial design (a method registered with ``polynomial``) steered per sample by
   the target's look D(t),
   clipped to its steering range), the steered beamformer
   is applied to the target image (the reference) and to the mixture;
3. fwSegSNR and SI-SDR as in the static study (input: the frontmost microphone), plus
   the framewise fwSegSNR averaged in bins of ``motion.frame_s`` seconds;
4. the same scenes with nothing moving (steering ``static``: the still head's RIRs and
   the t = 0 designs), and the framewise difference moving minus still, by the
   target's angle out of the head's horizontal plane (the same speech in both, so the
   difference is the motion's cost alone).

The scenario's ``noise:`` fields are interference in every scene, moving or still, at
their level re the still target image (:mod:`sim.evaluate.noise_fields`). A diffuse
field is isotropic: its cross-spectra at the microphones do not change when the head
turns or moves, so one rendering serves the moving head and the still one.

A design that lives on a ring (a method with a ``plane_theta_deg`` parameter, e.g.
``rlsfi_1d``) can only follow the target's azimuth; a sphere design follows azimuth
and elevation. Everything stays linear, so the mixture's output is the sum of the
sources' outputs.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import oaconvolve

from beamforming.registry import METHODS, method_params
from sim.blas import blas_threads
from sim.cache import Cache
from sim.evaluate.designs import TransferMemo, design_cached, polynomial_branches_cached
from sim.evaluate.noise_fields import plan_field
from sim.evaluate.plan import column, dry_signals, plan_manifest, run_plan
from sim.evaluate.progress import progress_bar
from sim.evaluate.scorer import MetricScorer
from sim.geometry import Directions
from sim.head.base import frontmost_mic
from sim.metrics import FwSegSnrReference, fwsegsnr_params
from sim.motion import MovingRenderer, pose_schedule
from sim.motion.steering import (
    PolynomialSteered,
    SteeredBeamformer,
    polynomial_coords,
    steering_looks,
)
from sim.radiation.spec import make_directivity
from sim.scenario import derive_seed, load_scenario
from sim.scenario.plugins import import_plugins
from sim.scene import build_head, build_room
from sim.signals.mix import apply_mic_gains, mismatch_gains
from sim.study.follow import FOLLOW, FOLLOW_COLUMNS, follow_errors, follow_steering, followed_looks
from sim.study.motion_report import write_motion_report

__all__ = ["MotionResult", "run_motion_study", "source_schedule"]


@dataclass(eq=False)
class MotionResult:
    """What :func:`run_motion_study` returns (see :mod:`sim.study.motion_report`)."""

    scenes: pd.DataFrame           # one row per (scene, steering)
    frames: pd.DataFrame           # framewise fwSegSNR in time bins
    track: pd.DataFrame            # the head's pose track (one row per pose)
    plane: pd.DataFrame            # framewise change against the still head, by plane angle
    plan: object
    timings: dict
    info: dict
    files: list = field(default_factory=list)
    #: per-frame DOA errors of ``follow_estimate`` steering (sim.study.follow), else None
    doa: pd.DataFrame | None = None


def source_schedule(scenario, name, position, n, head_position):
    """The pose schedule of one source (the head's motion plus the source's path)."""
    mo = scenario.motion
    h = scenario.head
    path = mo.source_path(name, position)
    face = [name] if name in mo.sources and mo.sources[name].facing == "path" else []
    return pose_schedule(mo.head_motion(head_position), {name: path}, n, scenario.fs,
                         head_position_m=head_position,
                         base_angles_deg=(h.yaw_deg, h.pitch_deg, h.roll_deg),
                         face_along_path=face, **mo.schedule_kwargs())


def _plane(method: str):
    """Where a method's designs live (its registered ``plane``): ``("ring", theta_deg)``
    for a horizontal design (at its ``plane_theta_deg``, default 90), else
    ``("sphere", 90.0)``."""
    if METHODS[method].plane == "horizontal":
        return "ring", float(method_params(method).get("plane_theta_deg", 90.0))
    return "sphere", 90.0


#: Bounds of the classes of the target's angle out of the head's horizontal plane, deg.
PLANE_BINS_DEG = (0.0, 5.0, 10.0, 15.0, 90.0)


def _plane_table(per_frame, plane_off, plan, steering, fw, fs, start: int = 0
                 ) -> pd.DataFrame:
    """Framewise fwSegSNR of the moving head minus that of the still head (the same
    scene, speech and channel), mean over scenes and frames, by the target's angle out
    of the head's horizontal plane at the frame (``|theta - 90|`` in the head frame);
    the scores begin at sample ``start``."""
    chans = ["input"] + list(plan.methods)
    rows = []
    for steer in steering:
        acc = {c: [[] for _ in PLANE_BINS_DEG[1:]] for c in chans}
        for idx, (t_pose, off) in plane_off.items():
            for c in chans:
                d = per_frame[(idx, steer, c)] - per_frame[(idx, "static", c)]
                t = (start + np.arange(d.size) * fw["skiprate"] + fw["winlength"] / 2) / fs
                cls = np.digitize(np.interp(t, t_pose, off), PLANE_BINS_DEG[1:-1])
                for j in range(len(PLANE_BINS_DEG) - 1):
                    acc[c][j].append(d[cls == j])
        for j in range(len(PLANE_BINS_DEG) - 1):
            r = {"steering": steer, "out_of_plane_deg":
                 f"{PLANE_BINS_DEG[j]:g}..{PLANE_BINS_DEG[j + 1]:g}"}
            for c in chans:
                v = np.concatenate(acc[c][j]) if acc[c][j] else np.zeros(0)
                r[f"{c}_change_db"] = float(v.mean()) if v.size else float("nan")
            r["frames"] = int(sum(a.size for a in acc[chans[0]][j]))
            if r["frames"]:
                rows.append(r)
    return pd.DataFrame(rows)


@dataclass
class MovingImages:
    """The N-channel image of every distinct (source name, position key): moving along
    its pose schedule, and with everything still (the reference of the motion's cost);
    ``field`` (N, n) the plan's noise fields and ``field_scales`` their factor per scene
    index (the still target image's RMS over the microphones), None without ``noise:``."""

    moving: dict
    still: dict
    schedules: dict
    field: np.ndarray | None = None
    field_scales: dict | None = None

    def noise(self, scene):
        """The noise fields of ``scene`` (N, n), or 0 without."""
        if self.field is None:
            return 0.0
        return self.field_scales[scene.index] * self.field


def moving_images(scenario, plan, head, room, dry: dict, n: int,
                  progress: bool) -> MovingImages:
    """:class:`MovingImages` of the plan's sources (the mismatch applied)."""
    mo = scenario.motion
    hp = np.asarray(room.head_position)
    rend = MovingRenderer(room)
    gains = mismatch_gains(head.n_mics, plan.mismatch, derive_seed(plan.seed, "mix"))
    wanted = dict.fromkeys(src for s in plan.scenes
                           for src in [(s.target, s.target_position), *s.interferers])
    out = MovingImages({}, {}, {})
    bar = progress_bar(len(wanted), progress, f"{plan.name}: moving images", unit="source")
    with blas_threads(1):
        for name, key in wanted:
            sch = source_schedule(scenario, name, key, n, hp)
            face = "path" if name in mo.sources and mo.sources[name].facing == "path" else None
            img = rend.image(dry[name], sch, name, n_out=n,
                             directivity=plan.source_directivity, facing=face)
            out.moving[(name, key)] = img if gains is None else apply_mic_gains(img, gains)
            out.schedules[(name, key)] = sch
            bar.update(1)
    bar.close()
    for name, key in wanted:
        h = room.rir(key, make_directivity(plan.source_directivity, key, hp))
        img = oaconvolve(h, dry[name][None, :], axes=1)[:, :n]   # once per source: no reuse
        out.still[(name, key)] = img if gains is None else apply_mic_gains(img, gains)
    out.field = plan_field(head, plan, n)     # isotropic: the same moving or still
    if out.field is not None:                 # scaled as sim.evaluate.noise_fields does
        out.field_scales = {s.index: float(np.sqrt(np.mean(
            out.still[(s.target, s.target_position)] ** 2))) for s in plan.scenes}
    return out


@dataclass
class MotionScores:
    """Scores per (scene index, steering) (``recs``), the framewise fwSegSNR in time
    bins (``frames``), per (scene, steering, channel) (``per_frame``), and the target's
    angle out of the head's plane over time per scene (``plane_off``)."""

    recs: dict
    frames: list = field(default_factory=list)
    per_frame: dict = field(default_factory=dict)
    plane_off: dict = field(default_factory=dict)
    doa: list = field(default_factory=list)      # per-frame DOA errors of follow_estimate
    start: int = 0          # first scored sample (after a wake segment)

    def add(self, prefix, steer, ref, outs, group, plan, frame_s: float,
            start: int = 0) -> None:
        """Score the outputs ``outs`` of the scenes ``group`` against ``ref`` from sample
        ``start`` on (the overlapped part after a wake segment)."""
        fs = plan.fs
        ref, outs = ref[..., start:], [y[..., start:] for y in outs]
        fw = fwsegsnr_params(fs)
        scorer = MetricScorer(ref, fs, plan.metrics)
        fwref = FwSegSnrReference(ref, fs)
        for s, y in zip(group, outs):
            vals = scorer.score(y, f"channel {prefix}, scene {s.index}, steering {steer}")
            self.recs[(s.index, steer)].update({column(prefix, m): v for m, v in vals.items()})
            fv = fwref.score_frames(y)
            self.per_frame[(s.index, steer, prefix)] = fv
            t = (np.arange(fv.size) * fw["skiprate"] + fw["winlength"] / 2) / fs
            b = np.floor(t / frame_s).astype(int)
            means = np.bincount(b, weights=fv) / np.maximum(np.bincount(b), 1)
            for j in np.unique(b):
                self.frames.append({"scene": s.index, "steering": steer, "channel": prefix,
                                    "time_s": start / fs + (j + 0.5) * frame_s,
                                    "fwsegsnr_db": means[j]})


@dataclass
class _Steering:
    """What steering a method needs: the head, its memo, the plan, the cache."""

    head: object
    memo: TransferMemo
    plan: object
    cache: Cache
    bank_step_deg: float
    n: int
    #: samples of the wake segment (``study.target_selection: wake`` with
    #: follow_estimate): the interferers are silent and nothing is scored before it
    start: int = 0

    def later(self, image):
        """An interferer's image silent before :attr:`start` (it starts after the wake)."""
        if not self.start:
            return image
        out = np.array(image, copy=True)
        out[..., :self.start] = 0.0
        return out


def _steered(st: _Steering, m: str, steer: str, sch, dirs):
    """The beamformer of method ``m`` under steering ``steer`` along the target's
    head-frame directions ``dirs`` (times ``sch.times_s``): a callable on images."""
    plan, fs, n = st.plan, st.plan.fs, st.n
    plane, ring_theta = _plane(m)
    if steer == "polynomial":
        pb = polynomial_branches_cached(
            st.head, m, fs=fs, length=plan.fir_length, params=plan.method_params.get(m),
            cache=st.cache, transfer=st.memo)
        return PolynomialSteered(pb["branches"], pb["exponents"], polynomial_coords(
            dirs, sch.times_s, pb["steering"], fs, n, plane), n)
    looks, idx = steering_looks(
        dirs if steer != "static" else dirs[:1], "fixed" if steer == "static" else steer,
        plane, st.bank_step_deg, ring_theta)
    firs = [design_cached(st.head, Directions.from_degrees(*lk), m, fs=fs,
                          length=plan.fir_length, params=plan.method_params.get(m),
                          cache=st.cache, transfer=st.memo).fir for lk in looks]
    return SteeredBeamformer(firs, idx, sch.hop if steer != "static" else n, n)


def _follow(st: _Steering, out: MotionScores, images: MovingImages, s, sch, dirs, mo,
            m0: int, study) -> None:
    """Scene ``s`` through every method steered towards its tracked estimate
    (:mod:`sim.study.follow`: the target chosen by ``study.target_selection``); its
    per-frame DOA errors into ``out.doa``."""
    timg = images.moving[(s.target, s.target_position)]
    iimg = st.later(sum(images.moving[src] for src in s.interferers)) + images.noise(s)
    policy = study.target_selection
    given = 1 + len(s.interferers) if study.n_sources == "known" else None
    f = followed_looks(timg + iimg, st.plan.fs, st.head, sch.times_s, policy,
                       mo.follow_method, mo.follow_frame_s, mo.follow_hop_s,
                       wake_s=study.wake_s, n_sources=given,
                       truth=dirs if policy == "oracle" else None)
    others = [(images.schedules[src].times_s, images.schedules[src].directions(src[0])[0])
              for src in s.interferers]
    out.doa.append(follow_errors(f, sch.times_s, dirs, others).assign(scene=s.index))
    out.add("input", FOLLOW, timg[m0], [timg[m0] + iimg[m0]], [s], st.plan, mo.frame_s,
            st.start)
    for m in st.plan.methods:
        sb = _steered(st, m, follow_steering(m), sch, f.directions)
        ref = sb(timg)
        out.add(m, FOLLOW, ref, [ref + sb(iimg)], [s], st.plan, mo.frame_s, st.start)


def steered_scores(scenario, plan, head, images: MovingImages, n: int, cache: Cache,
                   progress: bool) -> MotionScores:
    """Every scene through the input microphone and every (method, steering)."""
    mo = scenario.motion
    m0 = frontmost_mic(head)
    study = scenario.study
    wake = FOLLOW in mo.steering and study.target_selection == "wake"
    st = _Steering(head, TransferMemo(head), plan, cache, mo.bank_step_deg, n,
                   int(round(study.wake_s * plan.fs)) if wake else 0)
    groups: dict = {}
    for s in plan.scenes:
        groups.setdefault((s.target, s.target_position), []).append(s)
    steerings = ["static"] + list(mo.steering)
    out = MotionScores({(s.index, m): {} for s in plan.scenes for m in steerings},
                       start=st.start)
    bar = progress_bar(len(plan.scenes) * len(mo.steering), progress,
                       f"{plan.name}: scenes x steering", unit="scene")
    with blas_threads(1):
        for (tname, tkey), group in groups.items():
            sch = images.schedules[(tname, tkey)]
            dirs, _ = sch.directions(tname)
            for steer in steerings:
                if steer == FOLLOW:
                    for s in group:
                        _follow(st, out, images, s, sch, dirs, mo, m0, study)
                    continue
                imgs = images.still if steer == "static" else images.moving
                timg = imgs[(tname, tkey)]
                iimgs = [st.later(sum(imgs[src] for src in s.interferers)) + images.noise(s)
                         for s in group]
                out.add("input", steer, timg[m0], [timg[m0] + x[m0] for x in iimgs], group,
                        plan, mo.frame_s, st.start)
                for m in plan.methods:
                    sb = _steered(st, m, steer, sch, dirs)
                    ref = sb(timg)
                    out.add(m, steer, ref, [ref + sb(x) for x in iimgs], group, plan,
                            mo.frame_s, st.start)
            for s in group:
                out.plane_off[s.index] = (sch.times_s, np.abs(dirs.theta_deg - 90.0))
            bar.update(len(group) * len(mo.steering))
    bar.close()
    return out


def _scene_rows(plan, steerings, recs) -> pd.DataFrame:
    rows = []
    for s in plan.scenes:
        for steer in steerings:
            r = {"theta_int_deg": s.theta_int_deg, "target_azimuth_deg": s.target_azimuth_deg,
                 "interferer_azimuth_deg": s.interferer_azimuth_deg, "steering": steer}
            r.update(recs[(s.index, steer)])
            rows.append(r)
    df = pd.DataFrame.from_records(rows)
    chans = ["input"] + list(plan.methods)
    order = ["theta_int_deg", "target_azimuth_deg", "interferer_azimuth_deg", "steering"]
    df = df[order + [column(c, m) for m in plan.metrics for c in chans]]
    df = df.sort_values(order, ascending=[False, True, True, True], kind="stable")
    return df.reset_index(drop=True)


def _pose_track(plan, schedules) -> pd.DataFrame:
    """The pose track of the first scene: head angles and every source's head-frame
    direction, on the times of its finest schedule."""
    s0 = plan.scenes[0]
    tracks = [schedules[k].track() for k in
              [(s0.target, s0.target_position)] + list(s0.interferers)]
    base = max(tracks, key=len)["time_s"].to_numpy()
    track = pd.DataFrame({"time_s": base})
    for tr in tracks:
        for c in tr.columns:
            if c not in track and (c.startswith("head_") or c.endswith(
                    ("_azimuth_deg", "_theta_deg"))):
                track[c] = np.interp(base, tr["time_s"], tr[c])
    return track


def run_motion_study(scenario, quick: bool = False, out_dir=None, progress: bool = True,
                     cache=None, *, duration_s: float | None = None,
                     scene_filter=None) -> MotionResult:
    """Run the study of a scenario with a ``motion`` section (see the module docstring);
    write the report to ``out_dir`` if given."""
    t_start = time.perf_counter()
    timings: dict = {}
    if isinstance(scenario, (str, os.PathLike)):
        scenario = load_scenario(scenario)
    if scenario.motion is None:
        raise ValueError(f"scenario {scenario.name!r} has no 'motion' section; use "
                         "sim.study.run_study for static scenes")
    import_plugins(scenario.plugins)
    if not isinstance(cache, Cache):
        cache = Cache(cache)
    mo = scenario.motion
    plan = run_plan(scenario, quick, duration_s, scene_filter)
    head = build_head(scenario)
    room = build_room(scenario, head)
    dry = dry_signals(plan)
    n = len(next(iter(dry.values())))
    t0 = time.perf_counter()
    images = moving_images(scenario, plan, head, room, dry, n, progress)
    timings["images_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    scores = steered_scores(scenario, plan, head, images, n, cache, progress)
    timings["evaluation_s"] = time.perf_counter() - t0
    df = _scene_rows(plan, ["static"] + list(mo.steering), scores.recs)
    fr = pd.DataFrame.from_records(scores.frames)
    theta = {s.index: s.theta_int_deg for s in plan.scenes}
    fr.insert(1, "theta_int_deg", fr["scene"].map(theta))
    track = _pose_track(plan, images.schedules)
    timings["total_s"] = time.perf_counter() - t_start
    info = {"ref_mic": frontmost_mic(head), "n_samples": n, "duration_s": n / plan.fs,
            "n_scenes": len(plan.scenes), "n_images": len(images.moving),
            "poses": {f"{k[0]}@{k[1]}": v.n_poses for k, v in images.schedules.items()},
            "quick": quick, "scenario_path": getattr(scenario, "path", None)}
    plane = _plane_table(scores.per_frame, scores.plane_off, plan, mo.steering,
                         fwsegsnr_params(plan.fs), plan.fs, scores.start)
    result = MotionResult(scenes=df, frames=fr, track=track, plane=plane, plan=plan,
                          timings=timings, info=info)
    if scores.doa:
        result.doa = pd.concat(scores.doa, ignore_index=True)[list(FOLLOW_COLUMNS)]
    if out_dir is not None:
        written = []                     # first: a failing report keeps them
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        p = Path(out_dir) / "speech_manifest.csv"      # what dry_signals(plan) said
        plan_manifest(plan).to_csv(p, index=False, float_format="%.6f")
        written.append(p)
        if result.doa is not None:
            p = Path(out_dir) / "doa_errors.csv"
            result.doa.to_csv(p, index=False, float_format="%.6f")
            written.append(p)
        result.files = write_motion_report(result, out_dir) + written
    return result
