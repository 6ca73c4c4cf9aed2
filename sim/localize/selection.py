"""Which talker to listen to: the target chosen from what the robot hears, not the truth.

A localiser returns directions; a robot that steers its beamformer must also decide
which of them is its talker. The policies (``study.target_selection``):

* ``wake`` -- the target speaks alone first (a wake word, ``study.wake_s``) before the
  others start: the strongest direction of that segment is the target, and the look
  is locked (static study) or the track seeded (moving study) there;
* ``front`` -- the estimate nearest the head's facing direction
  (:data:`sim.geometry.FRONT`, the head frame's +y);
* ``loudest`` -- the strongest estimate (the largest vote density or spectrum peak);
* ``oracle`` -- the estimate nearest the true target direction: the identity of the
  talker is *given*. It is the only policy that reads the truth, it has its own
  function (:func:`oracle_choice`), and every table labels it "identity given".

:func:`detect_sources` localises an unknown number of talkers: the modes of
short-frame votes (:func:`sim.localize.estimate.estimate_doa`) whose vote density is at
least :data:`DETECTION_RATIO` of the strongest mode's (a detection threshold on the
vote spectrum), at most ``max_sources``; or exactly ``n_sources`` where a study gives
the robot the count (``study.n_sources: known``, labelled wherever it appears).

Framewise (the moving study's ``follow_estimate``, the LOCATA-style tasks), the
:data:`MAX_FRAME_PEAKS` strongest peaks of a frame whose spectrum is at least
:data:`FRAME_DETECTION_RATIO` of the frame's largest are its talkers
(:func:`frame_detections`).

:func:`choose_look` receives only what the robot has (the estimates, their strengths
and the wake segment's estimate): it has no argument through which a true direction,
a role or a true count could reach it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.geometry import FRONT, Directions, sphere_grid
from sim.localize.estimate import (
    DEFAULT_VOTE_FRAME_S,
    DEFAULT_VOTE_REFINE,
    check_inputs,
    estimate_doa_frames,
    vote_weights,
)
from sim.localize.votes import vote_modes

__all__ = ["POLICIES", "TRUTHLESS", "POLICY_LABELS", "DETECTION_RATIO", "MAX_SOURCES",
           "ROLE_GATE_DEG",
           "MAX_FRAME_PEAKS", "FRAME_DETECTION_RATIO", "Detected", "detect_sources",
           "frame_detections", "choose_look", "oracle_choice", "policy_label",
           "selection_name"]

#: Target selection policies (``study.target_selection``).
POLICIES = ("wake", "front", "loudest", "oracle")
#: The policies that read nothing the robot could not know.
TRUTHLESS = ("wake", "front", "loudest")
#: What each policy gives the robot, as the reports print it.
POLICY_LABELS = {
    "wake": "wake: the target speaks alone first; its direction then is locked",
    "front": "front: the estimate nearest the head's facing direction",
    "loudest": "loudest: the strongest estimate",
    "oracle": "oracle: the estimate nearest the true target (identity given)",
}
#: A vote mode is a talker when its density (over the votes left when it is found,
#: :func:`sim.localize.votes.vote_modes`) is at least this share of the strongest
#: mode's. Measured on the 84 scenes of scenarios/two_speaker.yaml (4 s, 64 ms votes,
#: two talkers of equal level): the second talker's share 0.33 at least (median 0.63),
#: a third mode's 0.27 at most (median 0.01): 0.3 counts two talkers in all 84 (0.25 and
#: 0.2 in 83); docs/measurements.md.
DETECTION_RATIO = 0.3
#: A look farther than this from every true source steers at no talker (``selected_role``
#: ``none``, scoring only): half the designs' 20 deg main lobe, deg.
ROLE_GATE_DEG = 10.0
#: Most talkers :func:`detect_sources` reports.
MAX_SOURCES = 4
#: Peaks a frame of a framewise estimate reports at most where the count is estimated
#: (:func:`frame_detections`).
MAX_FRAME_PEAKS = 3
#: A frame's further peak is a talker when its spectrum is at least this share of the
#: frame's largest (SRP-PHAT in [0, 1]; MUSIC's pseudo-spectrum >= 1). Not measured for
#: the LOCATA tasks (sim.locata.tasks); the moving study passes its own measured ratio
#: per policy (sim.study.follow.FOLLOW_DETECTION_RATIO: 0.9 for wake, where 0.6 kept
#: the target in 78 % of the frames against 90 %, tools/frame_detection_ratio.py).
FRAME_DETECTION_RATIO = 0.6


def selection_name(policy: str) -> str:
    """The policy's name in tables: ``oracle (identity given)`` for ``oracle``."""
    policy_label(policy)
    return "oracle (identity given)" if policy == "oracle" else policy


def policy_label(policy: str) -> str:
    """The report's label of ``policy`` (oracle: "identity given")."""
    if policy not in POLICY_LABELS:
        raise ValueError(f"target_selection must be one of {', '.join(POLICIES)}, got "
                         f"{policy!r}")
    return POLICY_LABELS[policy]


@dataclass(frozen=True, eq=False)
class Detected:
    """Talkers found in a signal.

    Attributes
    ----------
    directions : Directions
        The talkers, strongest first, head frame.
    strength : ndarray (K,)
        Vote density (or spectrum value) of each, in the order of ``directions``.
    """

    directions: Directions
    strength: np.ndarray

    @property
    def n(self) -> int:
        return self.directions.n


def detect_sources(signals, fs, head, method: str = "srp_phat",
                   grid: Directions | None = None, *,
                   vote_frame_s: float | None = DEFAULT_VOTE_FRAME_S,
                   n_sources: int | None = None, max_sources: int = MAX_SOURCES,
                   ratio: float = DETECTION_RATIO, band_hz=None,
                   refine: bool = DEFAULT_VOTE_REFINE) -> Detected:
    """Talkers in ``signals`` (N, T), their number estimated unless ``n_sources``.

    The strongest direction of every ``vote_frame_s`` frame (half overlapping) is a
    vote; the modes of the votes (:func:`sim.localize.votes.vote_modes`) whose density
    is at least ``ratio`` of the strongest mode's are the talkers (at most
    ``max_sources``). ``n_sources``: exactly that many modes (a count given to the
    robot). The votes are refined as :func:`sim.localize.estimate.estimate_doa`'s
    default (``refine``). ``vote_frame_s`` None: the ``n_sources`` strongest peaks of one spectrum of
    the whole signal (:func:`sim.localize.estimate.estimate_doa`; the count must then
    be given)."""
    check_inputs(signals, fs, head, 1, method, band_hz)
    if vote_frame_s is None:
        if n_sources is None:
            raise ValueError("the number of talkers is estimated from short-frame votes: "
                             "pass vote_frame_s (e.g. 0.064 s), or give n_sources")
        est = estimate_doa_frames(signals, fs, head, int(n_sources), method, grid, band_hz,
                                  frame_s=None)
        return Detected(est.directions[0], np.asarray(est.power[0], float))
    if not 0.0 < ratio <= 1.0:
        raise ValueError(f"ratio must lie in (0, 1], got {ratio!r}")
    k_max = int(n_sources) if n_sources is not None else int(max_sources)
    if not 1 <= k_max < int(head.n_mics):
        raise ValueError(f"n_sources / max_sources must lie in [1, {int(head.n_mics) - 1}]"
                         f", got {k_max}")
    est = estimate_doa_frames(signals, fs, head, 1, method, grid, band_hz,
                              frame_s=vote_frame_s, hop_s=vote_frame_s / 2, refine=refine)
    p = est.power[:, 0]
    weight = vote_weights(method, p)
    votes = np.array([d.vectors[0] for d in est.directions])
    d, dens = vote_modes(votes, weight, sphere_grid(5.0) if grid is None else grid, k_max)
    if n_sources is None:
        keep = dens >= ratio * dens[0]
        d, dens = d[np.flatnonzero(keep)], dens[keep]
    return Detected(d, np.asarray(dens, float))


def frame_detections(est, n_sources: int | None = None,
                     ratio: float = FRAME_DETECTION_RATIO) -> list[np.ndarray]:
    """The talkers of every frame of ``est`` (:class:`sim.localize.estimate.
    FrameEstimates`, peaks strongest first) as unit vectors (n_k, 3): the peaks whose
    spectrum is at least ``ratio`` of the frame's largest, or the first ``n_sources``
    where the count is given. A localiser that reports no strengths (a plugin's
    function: NaN power) keeps every direction it returned."""
    out = []
    for d, p in zip(est.directions, est.power):
        p = np.asarray(p, float)
        if n_sources is not None:
            out.append(d.vectors[:int(n_sources)])
        elif np.all(np.isnan(p)):
            out.append(d.vectors)
        else:
            out.append(d.vectors[p >= ratio * p[0]])
    return out


def choose_look(policy: str, detected: Detected, wake: Detected | None = None
                ) -> Directions:
    """The look (one direction) a truthless ``policy`` chooses from what the robot
    heard: ``detected`` in the scene's mixture and, for ``wake``, ``wake`` in the
    segment where the target spoke alone."""
    if policy not in TRUTHLESS:
        raise ValueError(f"choose_look takes a policy that needs no truth "
                         f"({', '.join(TRUTHLESS)}), got {policy!r}; 'oracle' is "
                         "oracle_choice")
    if policy == "wake":
        if wake is None or wake.n == 0:
            raise ValueError("target_selection 'wake' needs the wake segment's estimate")
        return wake.directions[:1]
    if policy == "loudest":
        return detected.directions[:1]
    cos = detected.directions.vectors @ FRONT.vectors[0]
    return detected.directions[[int(np.argmax(cos))]]


def oracle_choice(detected: Detected, true_target: Directions) -> Directions:
    """The estimate nearest the true target direction (identity given)."""
    cos = detected.directions.vectors @ true_target.vectors[0]
    return detected.directions[[int(np.argmax(cos))]]
