"""Steering a moving scene's beamformer towards the tracked estimate (``follow_estimate``).

The robot hears the scene's 12-channel mixture (every source's moving image), localises
the talkers of every analysis frame (:func:`sim.localize.estimate.estimate_doa_frames`,
``motion.follow_frame_s`` long every ``motion.follow_hop_s``; the talkers of a
frame detected by :func:`sim.localize.selection.frame_detections` with the measured
:data:`FOLLOW_DETECTION_RATIO` of the policy, so the number of talkers is not given;
``study.n_sources: known`` gives the true count instead, labelled) and tracks them
(:func:`sim.localize.tracking.track_directions`). Which track is the target is chosen
without the truth (``study.target_selection``, :mod:`sim.localize.selection`):

* ``wake`` -- the interferers start ``study.wake_s`` after the target (the scene's
  mixture with them silent before, for the robot and for the scores alike, which cover
  only the overlapped part, :func:`sim.study.motion.steered_scores`): the confirmed
  track with the most frames during the wake segment is the target, and the robot
  keeps that identity -- it follows that track; if the track dies, the confirmed
  track nearest the last look within the tracker's gate (``TrackerConfig.gate_deg``)
  takes over, else the last look is held;
* ``front`` -- every frame, the confirmed track nearest the head's facing direction;
* ``loudest`` -- every frame, the confirmed track nearest the frame's strongest peak;
* ``oracle`` -- every frame, the confirmed track nearest the target's true direction
  (identity given, :func:`oracle_frame_looks`), held where none lies within the gate.

Without a confirmed track a frame takes its raw estimates instead. A frame's look is
known when the frame ends, so each pose of the schedule is steered by the last frame
that ended before it: causal, one frame late at most (the poses before the first frame
ends take the first frame's look). The looks at the pose times then steer the bank or
the polynomial beamformer as the true directions do for ``bank`` / ``polynomial``
steering. :func:`followed_looks` is given the mixture and settings only; the errors
against the truth (:func:`follow_errors`) are computed after, for scoring.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from beamforming.registry import METHODS
from sim.geometry import FRONT, Directions
from sim.localize.estimate import estimate_doa_frames
from sim.localize.selection import (
    MAX_FRAME_PEAKS,
    POLICIES,
    ROLE_GATE_DEG,
    TRUTHLESS,
    frame_detections,
)
from sim.localize.tracking import TrackerConfig, track_directions

__all__ = ["FOLLOW", "FOLLOW_COLUMNS", "FOLLOW_DETECTION_RATIO", "FollowedLooks",
           "follow_steering", "followed_looks", "looks_from_frames", "oracle_frame_looks",
           "follow_errors"]

#: A frame's further peak is a talker when its spectrum is at least this share of the
#: frame's largest (:func:`sim.localize.selection.frame_detections`), per
#: ``study.target_selection``. Measured with ``tools/frame_detection_ratio.py --quick``
#: (ratios 0.3 .. 1.0; the same framewise SRP-PHAT estimates for every ratio and
#: policy; the share of the frames after the 1 s wake steered within 10 deg of the
#: target) on scenarios/turning_head_estimated.yaml (18 scenes, 540 frames) and
#: scenarios/walking_interferer.yaml (12 scenes, 276 frames): ``wake`` 90.2 % / 41.7 % at
#: 0.9 (77.8 % / 40.2 % at the former 0.6, 87.4 % / 42.0 % at 0.85, 90.2 % / 41.3 % at
#: 0.95; pooled 73.8 % against 65.1 %); ``front`` best at 0.6 (69.3 % / 43.1 %, 60.4 %
#: pooled; 56.0 % at 0.9); ``loudest`` best at 1.0, the frame's strongest peak alone
#: (49.4 % / 27.2 %); ``oracle`` (identity given) best at 0.9 (90.6 % / 54.3 %, 78.3 %
#: pooled against 72.4 % at 0.6; 0.95 ties, with a larger median error).
#: docs/measurements.md, "Steering from estimates".
FOLLOW_DETECTION_RATIO = {"wake": 0.9, "front": 0.6, "loudest": 1.0, "oracle": 0.9}
#: The moving study's steering that follows the estimate.
FOLLOW = "follow_estimate"
#: Columns of the moving study's ``doa_errors.csv`` (one row per scene and frame).
FOLLOW_COLUMNS = ("scene", "time_s", "true_azimuth_deg", "true_theta_deg",
                  "est_azimuth_deg", "est_theta_deg", "error_deg", "tracked",
                  "selected_role", "target_selection", "n_sources", "method")


def follow_steering(method: str) -> str:
    """The steering that follows the estimate for ``method``: ``polynomial`` for a
    polynomial design (a method registered with ``polynomial``, e.g. ``rlsfip_1d``),
    else ``bank``."""
    return "polynomial" if METHODS[method].is_polynomial else "bank"


@dataclass(frozen=True)
class FollowedLooks:
    """The looks at the pose times (``directions``) and the per-frame looks
    (``frames``: ``time_s``, ``look`` (K, 3), ``tracked``)."""

    directions: Directions
    times_s: np.ndarray
    looks: np.ndarray
    tracked: np.ndarray
    policy: str
    n_sources: str
    method: str


def _by_frame(points) -> dict:
    by: dict = {}
    for p in points:
        by.setdefault(p.frame, []).append((p.track_id, p.vector))
    return by


def _wake_track(by: dict, times_s, wake_s: float):
    counts: dict = {}
    for k, t in enumerate(times_s):
        if t < wake_s:
            for tid, _ in by.get(k, []):
                counts[tid] = counts.get(tid, 0) + 1
    return max(counts, key=lambda i: (counts[i], -i)) if counts else None


def _truthless_looks(policy, est, meas, by, wake_s, gate_deg):
    cos_gate = np.cos(np.deg2rad(gate_deg))
    target = _wake_track(by, est.times_s, wake_s) if policy == "wake" else None
    looks, tracked = [], []
    for k in range(len(est.times_s)):
        tracks = by.get(k, [])
        cand = np.array([v for _, v in tracks]) if tracks else meas[k]
        if policy == "wake":
            ids = [tid for tid, _ in tracks]
            if target in ids:
                looks.append(tracks[ids.index(target)][1])
                tracked.append(True)
                continue
            if not looks or len(cand) == 0:       # before a track: the frame's strongest
                looks.append(looks[-1] if looks else est.directions[k].vectors[0])
                tracked.append(False)
                continue
            cos = cand @ looks[-1]
            j = int(np.argmax(cos))
            if cos[j] >= cos_gate:                # the target's track lost: the nearest
                if tracks:
                    target = tracks[j][0]
                looks.append(cand[j])
                tracked.append(bool(tracks))
            else:                                 # none near: hold the last look
                looks.append(looks[-1])
                tracked.append(False)
            continue
        ref = FRONT.vectors[0] if policy == "front" else est.directions[k].vectors[0]
        looks.append(cand[int(np.argmax(cand @ ref))])
        tracked.append(bool(tracks))
    return np.array(looks), np.array(tracked)


def oracle_frame_looks(est, meas, by, truth_at, gate_deg: float):
    """(K, 3) looks and tracked flags, the track nearest the truth each frame (identity
    given): ``truth_at(t)`` is the target's true unit vector at time ``t``."""
    looks, tracked = [], []
    cos_gate = np.cos(np.deg2rad(gate_deg))
    for k, t in enumerate(est.times_s):
        tracks = by.get(k, [])
        cand = np.array([v for _, v in tracks]) if tracks else est.directions[k].vectors
        cos = cand @ truth_at(t)
        best = int(np.argmax(cos))
        if cos[best] < cos_gate and looks:      # none is the target's: hold the last look
            looks.append(looks[-1])
            tracked.append(False)
        else:
            looks.append(cand[best])
            tracked.append(bool(tracks))
    return np.array(looks), np.array(tracked)


def _check_policy(policy: str, truth, ratio) -> None:
    if ratio is not None and not 0.0 < float(ratio) <= 1.0:
        raise ValueError(f"ratio must lie in (0, 1], got {ratio!r}")
    if policy not in POLICIES:
        raise ValueError(f"target_selection must be one of {', '.join(POLICIES)}, got "
                         f"{policy!r}")
    if (policy == "oracle") != (truth is not None):
        raise ValueError("the truth is passed to 'oracle' only (identity given); the "
                         f"policy {policy!r} " + ("needs it" if policy == "oracle" else
                                                  "must not be given it"))


def _truth_at(pose_t, tv):
    def at(t):
        return tv[min(int(np.searchsorted(pose_t, t, side="right")) - 1, len(tv) - 1)
                  if t >= pose_t[0] else 0]
    return at


def followed_looks(mixture, fs: float, head, pose_times_s, policy: str, method: str,
                   frame_s: float, hop_s: float, grid: Directions | None = None, *,
                   wake_s: float = 1.0, n_sources: int | None = None,
                   truth: Directions | None = None,
                   ratio: float | None = None) -> FollowedLooks:
    """The tracked target direction held at every pose time (see the module docstring).

    Parameters
    ----------
    mixture : ndarray (N, n)
        The scene's microphone signals (for ``wake``: the interferers silent for the
        first ``wake_s``).
    fs : float
        Sampling rate, Hz.
    head : HeadModel
    pose_times_s : ndarray (P,)
        Pose times of the schedule, s.
    policy : str
        ``study.target_selection``: one of :data:`sim.localize.selection.POLICIES`.
    method : str
        A localiser of :data:`sim.localize.registry.LOCALIZERS`.
    frame_s, hop_s : float
        Analysis frame length and hop, s.
    grid : Directions, optional
        Search grid (default the 5-deg sphere grid).
    wake_s : float
        How long the target speaks alone at the start (``wake``), s.
    n_sources : int, optional
        The count given to the robot (``study.n_sources: known``); None: estimated.
    truth : Directions, optional
        The target's true head-frame direction at each pose time (P): read by
        ``oracle`` only (identity given), refused otherwise.
    ratio : float, optional
        A frame's peaks at least this share of its largest are its talkers (where the
        count is estimated); default :data:`FOLLOW_DETECTION_RATIO` of ``policy``.
    """
    _check_policy(policy, truth, ratio)
    n_peaks = MAX_FRAME_PEAKS if n_sources is None else int(n_sources)
    est = estimate_doa_frames(mixture, fs, head, n_peaks, method, grid,
                              frame_s=frame_s, hop_s=hop_s)
    return looks_from_frames(est, pose_times_s, policy, method, frame_s, wake_s=wake_s,
                             n_sources=n_sources, truth=truth, ratio=ratio)


def looks_from_frames(est, pose_times_s, policy: str, method: str, frame_s: float, *,
                      wake_s: float = 1.0, n_sources: int | None = None,
                      truth: Directions | None = None,
                      ratio: float | None = None) -> FollowedLooks:
    """:func:`followed_looks` from the framewise estimates ``est``
    (:class:`sim.localize.estimate.FrameEstimates`, peaks strongest first, the frames
    ``frame_s`` long) instead of the mixture: the frames' talkers
    (:func:`sim.localize.selection.frame_detections` with ``ratio``, default
    :data:`FOLLOW_DETECTION_RATIO` of ``policy``), their tracks and the policy's looks.
    The other parameters are :func:`followed_looks`'."""
    _check_policy(policy, truth, ratio)
    ratio = FOLLOW_DETECTION_RATIO[policy] if ratio is None else float(ratio)
    pose_t = np.asarray(pose_times_s, float)
    meas = frame_detections(est, n_sources, ratio)
    config = TrackerConfig()
    by = _by_frame(track_directions(est.times_s, meas, config))
    if policy in TRUTHLESS:
        looks, tracked = _truthless_looks(policy, est, meas, by, wake_s, config.gate_deg)
    else:
        looks, tracked = oracle_frame_looks(est, meas, by, _truth_at(pose_t, truth.vectors),
                                            config.gate_deg)
    ready = est.times_s + frame_s / 2                   # a frame's look is known at its end
    idx = np.clip(np.searchsorted(ready, pose_t, side="right") - 1, 0, len(looks) - 1)
    return FollowedLooks(Directions.from_vectors(looks[idx]), np.asarray(est.times_s),
                         looks, tracked, policy,
                         "estimated" if n_sources is None else "known", method)


def follow_errors(f: FollowedLooks, pose_times_s, truth: Directions,
                  interferers: list | None = None) -> pd.DataFrame:
    """Per-frame errors of the looks against the truth (scoring only):
    :data:`FOLLOW_COLUMNS` without ``scene``. ``interferers``: ``(pose times (Q,),
    Directions of Q)`` of each interferer's true head-frame direction, for
    ``selected_role``."""
    pose_t = np.asarray(pose_times_s, float)
    at = _truth_at(pose_t, truth.vectors)
    others = [_truth_at(np.asarray(t, float), d.vectors) for t, d in (interferers or [])]
    d = Directions.from_vectors(f.looks)
    tv = np.array([at(x) for x in f.times_s])
    t = Directions.from_vectors(tv)
    err = np.rad2deg(np.arccos(np.clip(np.sum(d.vectors * tv, axis=1), -1.0, 1.0)))
    roles = []
    for k, x in enumerate(f.times_s):
        ang = [err[k]] + [float(np.rad2deg(np.arccos(np.clip(o(x) @ f.looks[k], -1, 1))))
                          for o in others]
        j = int(np.argmin(ang))
        roles.append("none" if ang[j] > ROLE_GATE_DEG else
                     ("target" if j == 0 else "interferer"))
    sel = "oracle (identity given)" if f.policy == "oracle" else f.policy
    return pd.DataFrame({"time_s": f.times_s, "true_azimuth_deg": t.azimuth_deg,
                         "true_theta_deg": t.theta_deg, "est_azimuth_deg": d.azimuth_deg,
                         "est_theta_deg": d.theta_deg, "error_deg": err,
                         "tracked": f.tracked, "selected_role": roles,
                         "target_selection": sel, "n_sources": f.n_sources,
                         "method": f.method})
