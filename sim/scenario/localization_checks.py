"""Checks of the ``localization`` section against the rest of a scenario, at load time.

Everything a task needs from the other sections is checked before any task is rendered
(:mod:`sim.locata.tasks`): the analysis band against the sampling rate, the analysis
frame against the STFT, the talkers against ``sources`` and against the head's
microphones (a localiser resolves at most ``n_mics - 1`` talkers), and every moving task
against the ``motion`` section (a "moving head" task whose head never moves, or a
"moving talkers" task none of whose talkers has a path, would silently score a static
task under the moving task's name).
"""

from __future__ import annotations

import math

from sim.localize.frames import DEFAULT_NFFT

__all__ = ["localization_problems", "look_problems", "head_mic_count", "head_moves"]


def head_mic_count(head) -> int | None:
    """The number of microphones of a scenario's ``head`` section (None where it cannot
    be known without the problems reported elsewhere): its ``n_mics``, else what the
    head model told at load (:attr:`sim.scenario.head.HeadConfig.mic_count`)."""
    return head.mic_count


def _angle_moves(v) -> bool:
    if isinstance(v, (int, float)):
        return False                          # a constant offset: the head is turned
    amp = getattr(v, "amplitude_deg", None)
    if amp is not None:
        return amp != 0.0
    values = getattr(v, "values_deg", None)
    return values is None or len(set(values)) > 1


def head_moves(motion) -> bool:
    """Whether a ``motion`` section moves the head (an angle that changes, or a path)."""
    if motion is None:
        return False
    h = motion.head
    return h.path is not None or any(_angle_moves(a) for a in
                                     (h.yaw_deg, h.pitch_deg, h.roll_deg))


def localization_problems(sc) -> list:
    """Problems ``[(location, message)]`` of ``sc.localization`` against ``sc``."""
    cfg = sc.localization
    problems = []
    nyquist = sc.fs / 2
    lo, hi = cfg.band_hz
    if hi >= nyquist:
        problems.append((("localization", "band_hz"), (
            f"high edge {hi:g} Hz must be below fs/2 = {nyquist:g} Hz (fs = {sc.fs} Hz); "
            f"pass band_hz: [{lo:g}, {min(4000.0, 0.45 * sc.fs):g}] or raise fs")))
    elif 0 < lo < hi and math.ceil(lo * DEFAULT_NFFT / sc.fs) > \
            math.floor(hi * DEFAULT_NFFT / sc.fs):
        problems.append((("localization", "band_hz"), (
            f"[{lo:g}, {hi:g}] Hz holds no STFT bin (spacing {sc.fs / DEFAULT_NFFT:g} Hz); "
            "pass a wider band")))
    if cfg.frame_s * sc.fs < DEFAULT_NFFT:
        problems.append((("localization", "frame_s"), (
            f"{cfg.frame_s:g} s is shorter than one STFT frame ({DEFAULT_NFFT} samples = "
            f"{DEFAULT_NFFT / sc.fs:g} s at fs = {sc.fs} Hz); pass frame_s >= "
            f"{DEFAULT_NFFT / sc.fs:g}")))
    names = [s.name for s in sc.sources]
    n_mics = head_mic_count(sc.head)
    mo = sc.motion
    for i, task in enumerate(cfg.tasks):
        where = ("localization", "tasks", i)
        unknown = [n for n in task.sources if n not in names]
        if unknown:
            problems.append(((*where, "sources"), (
                f"task {task.task}: no source named {', '.join(map(repr, unknown))} "
                f"(sources: {', '.join(names) or 'none'})")))
        if n_mics is not None and len(task.sources) > n_mics - 1:
            problems.append(((*where, "sources"), (
                f"task {task.task} has {len(task.sources)} talkers; a head of {n_mics} "
                f"microphones localises at most {n_mics - 1} (n_mics - 1): list fewer "
                "talkers or use a head with more microphones")))
        if task.moving_head and not head_moves(mo):
            problems.append(((*where, "moving_head"), (
                f"task {task.task} is a moving-head task but the scenario's motion.head "
                "never moves the head (no changing yaw/pitch/roll and no path); add "
                "head motion under motion.head or set moving_head: false")))
        if task.moving_sources and not any(n in (mo.sources if mo else {})
                                           for n in task.sources):
            problems.append(((*where, "moving_sources"), (
                f"task {task.task} moves its talkers but none of "
                f"{', '.join(task.sources)} has a path under motion.sources; add one or "
                "set moving_sources: false")))
    return problems


def look_problems(sc) -> list:
    """Problems of a study's estimated looks (``study.looks`` with ``estimated``):
    the localised stretch and its vote frames against the STFT, found at load rather
    than by the localiser after the RIRs are rendered."""
    st = sc.study
    if st is None or "estimated" not in st.looks:
        return []
    problems = []
    frame = DEFAULT_NFFT / sc.fs
    if st.look_duration_s < frame:
        problems.append((("study", "look_duration_s"), (
            f"{st.look_duration_s:g} s is shorter than one STFT frame of the localiser "
            f"({DEFAULT_NFFT} samples = {frame:g} s at fs = {sc.fs} Hz); pass >= {frame:g}")))
    v = st.look_vote_frame_s
    if v is not None and v < frame:
        problems.append((("study", "look_vote_frame_s"), (
            f"{v:g} s is shorter than one STFT frame of the localiser ({DEFAULT_NFFT} "
            f"samples = {frame:g} s at fs = {sc.fs} Hz); pass >= {frame:g} or null")))
    elif v is not None and v > st.look_duration_s:
        problems.append((("study", "look_vote_frame_s"), (
            f"{v:g} s is longer than the localised stretch look_duration_s = "
            f"{st.look_duration_s:g} s; pass a shorter frame or a longer stretch")))
    return problems
