"""The static study's estimated looks: localised from each scene's mixture (closed loop).

A robot has no oracle of its talker's direction. With ``study.looks: estimated``
every scene's look is found from what the robot hears: the first
``study.look_duration_s`` of the scene's 12-channel *mixture* (target and every
interferer through their RIRs, the microphone mismatch folded in, the sensor
self-noise added where the scenario has it, the ``noise:`` fields at their level re
the target, the same renders the scores hear, :mod:`sim.evaluate.noise_fields`),
localised with the head's nominal
transfer functions (:func:`sim.localize.estimate.estimate_doa`, method
``study.look_method``, modes of ``study.look_vote_frame_s`` frame
votes). The target image alone is never used:
the robot does not have it.

Which estimate is the target is decided without the truth (``study.target_selection``,
:mod:`sim.localize.selection`): ``wake`` -- the target first speaks alone for
``study.wake_s`` (its last ``wake_s`` of speech rendered alone through its RIR, with
the scene's self-noise and noise fields, before the scored scene; the scored scene is
the overlapped
part, unchanged) and the direction heard then is locked as the look; ``front`` -- the
estimate nearest the head's facing direction; ``loudest`` -- the strongest estimate;
``oracle`` -- the estimate nearest the true target (identity given, labelled so). The
number of talkers in the mixture is estimated (a threshold on the vote density,
:func:`sim.localize.selection.detect_sources`) unless ``study.n_sources: known`` gives
the robot the true count (labelled). :func:`heard_look` chooses the look from the
heard signals alone; the truth enters afterwards, for scoring only: ``selected_role``
of ``doa_errors.csv`` is the role of the true source nearest the look (``none`` if
farther than :data:`ROLE_GATE_DEG`).

The estimate is rounded to :data:`LOOK_ROUND_DEG` before the design, so scenes whose
estimates agree share one cached design (:func:`sim.evaluate.designs.design_cached`
keys designs by the look); the rounding moves the look by at most half of it, small
against the 20 deg main lobe.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
from scipy.signal import oaconvolve

from sim.evaluate.noise_fields import field_scales, plan_field
from sim.evaluate.plan import StudyPlan
from sim.evaluate.scene_designs import scene_noise
from sim.geometry import Directions, sphere_grid
from sim.localize.measures import azimuth_error_deg, match_directions
from sim.localize.selection import (
    ROLE_GATE_DEG,
    Detected,
    choose_look,
    detect_sources,
    oracle_choice,
)

__all__ = ["LOOK_ROUND_DEG", "ROLE_GATE_DEG", "DOA_COLUMNS", "rounded_look", "scene_mixture",
           "wake_segment", "heard_look", "selected_role", "estimated_looks", "steered_plan"]

#: Grid the estimated looks are rounded to, deg (azimuth and theta).
LOOK_ROUND_DEG = 0.5
#: Columns of ``doa_errors.csv`` (one row per scene).
DOA_COLUMNS = ("scene", "theta_int_deg", "target_azimuth_deg", "interferer_azimuth_deg",
               "true_azimuth_deg", "true_theta_deg", "est_azimuth_deg", "est_theta_deg",
               "look_azimuth_deg", "look_theta_deg", "azimuth_error_deg", "theta_error_deg",
               "error_deg", "target_found_error_deg", "interferer_error_deg",
               "n_estimated", "n_sources", "target_selection", "selected_role", "method")


def rounded_look(d: Directions, step_deg: float = LOOK_ROUND_DEG) -> Directions:
    """The single direction ``d`` with azimuth and theta rounded to ``step_deg``."""
    az = np.round(float(d.azimuth_deg[0]) / step_deg) * step_deg % 360.0
    th = float(np.clip(np.round(float(d.theta_deg[0]) / step_deg) * step_deg, 0.0, 180.0))
    return Directions.from_degrees([az], [th])


def scene_mixture(scene, rirs, dry, n: int, noise_std: float | None = None,
                  seed: int = 0, field: np.ndarray | None = None) -> np.ndarray:
    """The (N, n) microphone signals of a study scene: every source through its RIR
    (``rirs[position key]``, (N, T)), plus the scene's self-noise if ``noise_std``,
    plus ``field`` (N, >= n, the scene's noise fields at their level) if given."""
    sources = [(scene.target, scene.target_position), *scene.interferers]
    first = np.asarray(rirs[scene.target_position], float)
    x = np.zeros((first.shape[0], n))
    for name, key in sources:      # localisation input, not a scored render: plain float64
        x += oaconvolve(np.asarray(rirs[key], float), dry[name][None, :n], axes=1)[:, :n]
    if noise_std is not None:
        x += scene_noise(first.shape[0], n, noise_std, seed, scene.index)
    if field is not None:
        x += field[:, :n]
    return x


def wake_segment(scene, rirs, dry, n_wake: int, noise_std: float | None = None,
                 seed: int = 0, field: np.ndarray | None = None) -> np.ndarray:
    """The (N, n_wake) signals of the target speaking alone before the scene (``wake``):
    the last ``n_wake`` samples of its dry signal (not the scene's first seconds, which
    the mixture's localisation hears) through its RIR, plus self-noise if
    ``noise_std`` (its own draw, seeded apart from the scene's) and the last ``n_wake``
    samples of ``field`` (N, >= n_wake; the noise fields go on while the target is
    alone) if given."""
    rir = np.asarray(rirs[scene.target_position], float)
    x = oaconvolve(rir, dry[scene.target][None, -n_wake:], axes=1)[:, :n_wake]
    if noise_std is not None:
        x += scene_noise(rir.shape[0], n_wake, noise_std, seed + 1, scene.index)
    if field is not None:
        x += field[:, field.shape[1] - n_wake:]
    return x


def heard_look(mixture, wake, fs: float, head, policy: str, method: str,
               grid: Directions, vote_frame_s: float | None,
               n_sources: int | None = None) -> tuple[Directions, Detected]:
    """``(look, detected)``: the talkers detected in ``mixture`` (N, n) and the look the
    truthless ``policy`` chooses (``wake``: from ``wake`` (N, m), the target alone).
    ``n_sources``: the count given to the robot (``study.n_sources: known``), None:
    estimated. It is given signals and settings only: no true direction, role or
    scene reaches it."""
    detected = detect_sources(mixture, fs, head, method, grid, vote_frame_s=vote_frame_s,
                              n_sources=n_sources)
    woken = None if policy != "wake" else detect_sources(
        wake, fs, head, method, grid, vote_frame_s=vote_frame_s, n_sources=1)
    return choose_look(policy, detected, woken), detected


def selected_role(look: Directions, target: Directions, interferers: Directions,
                  gate_deg: float = ROLE_GATE_DEG) -> str:
    """``target``, ``interferer`` or ``none``: the role of the true source nearest the
    look, ``none`` if every one is farther than ``gate_deg`` (scoring only)."""
    truth = np.vstack([target.vectors, interferers.vectors])
    ang = np.rad2deg(np.arccos(np.clip(truth @ look.vectors[0], -1.0, 1.0)))
    i = int(np.argmin(ang))
    if ang[i] > gate_deg:
        return "none"
    return "target" if i == 0 else "interferer"


def _estimate_row(scene, look_est: Directions, detected: Detected, study,
                  n_given: int | None) -> tuple[dict, Directions]:
    interferers = Directions.from_degrees(*zip(*scene.null_directions_deg))
    truth = np.vstack([scene.look.vectors, interferers.vectors])
    m = match_directions(truth, detected.directions.vectors, 180.0)
    err = dict(zip((r for r, _ in m.pairs), m.error_deg))
    look = rounded_look(look_est)
    t_az, t_th = float(scene.look.azimuth_deg[0]), float(scene.look.theta_deg[0])
    return dict(
        scene=scene.index, theta_int_deg=scene.theta_int_deg,
        target_azimuth_deg=scene.target_azimuth_deg,
        interferer_azimuth_deg=scene.interferer_azimuth_deg,
        true_azimuth_deg=t_az, true_theta_deg=t_th,
        est_azimuth_deg=float(look_est.azimuth_deg[0]),
        est_theta_deg=float(look_est.theta_deg[0]),
        look_azimuth_deg=float(look.azimuth_deg[0]), look_theta_deg=float(look.theta_deg[0]),
        azimuth_error_deg=float(azimuth_error_deg(t_az, look_est.azimuth_deg[0])),
        theta_error_deg=abs(float(look_est.theta_deg[0]) - t_th),
        error_deg=float(np.rad2deg(scene.look.angle_to(look_est)[0, 0])),
        target_found_error_deg=float(err.get(0, np.nan)),
        interferer_error_deg=float(np.mean([err[i] for i in err if i > 0]))
        if any(i > 0 for i in err) else float("nan"),
        n_estimated=detected.n,
        n_sources="known" if n_given is not None else "estimated",
        target_selection=study.target_selection,
        selected_role=selected_role(look_est, scene.look, interferers),
        method=study.look_method), look


def estimated_looks(plan: StudyPlan, head, rirs, dry, study, grid_step_deg: float,
                    noise_stds: dict | None = None, progress=None
                    ) -> tuple[dict, pd.DataFrame]:
    """``({scene index: look}, doa table)``: every scene's look chosen from what the
    robot hears (see the module docstring); ``study`` is the scenario's study section
    (``look_method``, ``look_duration_s``, ``look_vote_frame_s``,
    ``target_selection``, ``wake_s``, ``n_sources``), the search grid the
    ``grid_step_deg`` sphere grid. The truth is read after the choice, for the table
    (and by ``oracle``, which is given the identity)."""
    n_avail = len(next(iter(dry.values())))
    n = min(n_avail, int(round(study.look_duration_s * plan.fs)))
    n_wake = min(n_avail, int(round(study.wake_s * plan.fs)))
    grid = sphere_grid(grid_step_deg)
    field = plan_field(head, plan, n_avail)       # the scored scenes' own fields
    scales = None if field is None else field_scales(plan, dry, rirs, n_avail)
    looks, rows = {}, []
    for s in plan.scenes:
        std = None if noise_stds is None else noise_stds.get(s.index)
        f = None if field is None else scales[s.index] * field
        x = scene_mixture(s, rirs, dry, n, std, plan.seed, f)
        wake = wake_segment(s, rirs, dry, n_wake, std, plan.seed, f) \
            if study.target_selection == "wake" else None
        given = 1 + len(s.interferers) if study.n_sources == "known" else None
        if study.target_selection == "oracle":           # the identity is given
            detected = detect_sources(x, plan.fs, head, study.look_method, grid,
                                      vote_frame_s=study.look_vote_frame_s,
                                      n_sources=given)
            look = oracle_choice(detected, s.look)
        else:
            look, detected = heard_look(x, wake, plan.fs, head, study.target_selection,
                                        study.look_method, grid,
                                        study.look_vote_frame_s, given)
        row, looks[s.index] = _estimate_row(s, look, detected, study, given)
        rows.append(row)
        if progress is not None:
            progress.update(1)
    return looks, pd.DataFrame.from_records(rows, columns=list(DOA_COLUMNS))


def steered_plan(plan: StudyPlan, looks: dict | None) -> StudyPlan:
    """``plan`` with every scene's look replaced by ``looks[index]`` (None: as is)."""
    if looks is None:
        return plan
    return replace(plan, scenes=[replace(s, look=looks[s.index]) for s in plan.scenes])
