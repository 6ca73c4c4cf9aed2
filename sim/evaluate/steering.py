"""Closed-loop steering of the static study: looks localised from each scene's mixture.

A robot has no oracle of its talker's direction. With ``study.steering: estimated``
every scene's look is found from what the robot hears: the first
``study.steering_duration_s`` of the scene's 12-channel *mixture* (target and every
interferer through their RIRs, the microphone mismatch folded in, the sensor
self-noise added where the scenario has it), localised with the head's nominal
transfer functions (:func:`sim.localize.estimate.estimate_doa`, method
``study.steering_method``, one talker per source of the scene, modes of
``study.steering_vote_frame_s`` frame votes). The target image alone is never used:
the robot does not have it.

Which estimate is the target is decided from the truth (the one-to-one assignment of
the estimates to the scene's true directions, :func:`sim.localize.measures.
match_directions`): choosing the talker to listen to is speaker identification, not
localisation, and this measures localisation's cost alone.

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

from sim.evaluate.plan import StudyPlan
from sim.evaluate.scene_designs import scene_noise
from sim.geometry import Directions, sphere_grid
from sim.localize.estimate import estimate_doa
from sim.localize.measures import azimuth_error_deg, match_directions

__all__ = ["LOOK_ROUND_DEG", "DOA_COLUMNS", "rounded_look", "scene_mixture",
           "estimated_looks", "steered_plan"]

#: Grid the estimated looks are rounded to, deg (azimuth and theta).
LOOK_ROUND_DEG = 0.5
#: Columns of ``doa_errors.csv`` (one row per scene).
DOA_COLUMNS = ("scene", "theta_int_deg", "target_azimuth_deg", "interferer_azimuth_deg",
               "true_azimuth_deg", "true_theta_deg", "est_azimuth_deg", "est_theta_deg",
               "look_azimuth_deg", "look_theta_deg", "azimuth_error_deg", "theta_error_deg",
               "error_deg", "interferer_error_deg", "method")


def rounded_look(d: Directions, step_deg: float = LOOK_ROUND_DEG) -> Directions:
    """The single direction ``d`` with azimuth and theta rounded to ``step_deg``."""
    az = np.round(float(d.azimuth_deg[0]) / step_deg) * step_deg % 360.0
    th = float(np.clip(np.round(float(d.theta_deg[0]) / step_deg) * step_deg, 0.0, 180.0))
    return Directions.from_degrees([az], [th])


def scene_mixture(scene, rirs, dry, n: int, noise_std: float | None = None,
                  seed: int = 0) -> np.ndarray:
    """The (N, n) microphone signals of a study scene: every source through its RIR
    (``rirs[position key]``, (N, T)), plus the scene's self-noise if ``noise_std``."""
    sources = [(scene.target, scene.target_position), *scene.interferers]
    first = np.asarray(rirs[scene.target_position], float)
    x = np.zeros((first.shape[0], n))
    for name, key in sources:      # localisation input, not a scored render: plain float64
        x += oaconvolve(np.asarray(rirs[key], float), dry[name][None, :n], axes=1)[:, :n]
    if noise_std is not None:
        x += scene_noise(first.shape[0], n, noise_std, seed, scene.index)
    return x


def _estimate_row(scene, est: Directions, truth: np.ndarray, method: str) -> dict:
    m = match_directions(truth, est.vectors, 180.0)
    pick = dict(m.pairs)
    target = Directions.from_vectors(est.vectors[pick[0]][None, :])
    look = rounded_look(target)
    t_az, t_th = float(scene.look.azimuth_deg[0]), float(scene.look.theta_deg[0])
    err = dict(zip((r for r, _ in m.pairs), m.error_deg))
    return dict(
        scene=scene.index, theta_int_deg=scene.theta_int_deg,
        target_azimuth_deg=scene.target_azimuth_deg,
        interferer_azimuth_deg=scene.interferer_azimuth_deg,
        true_azimuth_deg=t_az, true_theta_deg=t_th,
        est_azimuth_deg=float(target.azimuth_deg[0]), est_theta_deg=float(target.theta_deg[0]),
        look_azimuth_deg=float(look.azimuth_deg[0]), look_theta_deg=float(look.theta_deg[0]),
        azimuth_error_deg=float(azimuth_error_deg(t_az, target.azimuth_deg[0])),
        theta_error_deg=abs(float(target.theta_deg[0]) - t_th),
        error_deg=float(err[0]),
        interferer_error_deg=float(np.mean([err[i] for i in err if i > 0]))
        if len(err) > 1 else float("nan"),
        method=method), look


def estimated_looks(plan: StudyPlan, head, rirs, dry, study, grid_step_deg: float,
                    noise_stds: dict | None = None, progress=None
                    ) -> tuple[dict, pd.DataFrame]:
    """``({scene index: look}, doa table)``: every scene's target localised from its
    mixture (see the module docstring); ``study`` is the scenario's study section
    (``steering_method``, ``steering_duration_s``, ``steering_vote_frame_s``), the
    search grid the ``grid_step_deg`` sphere grid."""
    n_avail = len(next(iter(dry.values())))
    n = min(n_avail, int(round(study.steering_duration_s * plan.fs)))
    grid = sphere_grid(grid_step_deg)
    looks, rows = {}, []
    for s in plan.scenes:
        std = None if noise_stds is None else noise_stds.get(s.index)
        x = scene_mixture(s, rirs, dry, n, std, plan.seed)
        truth = np.vstack([s.look.vectors] + [
            Directions.from_degrees([a], [t]).vectors for a, t in s.null_directions_deg])
        est = estimate_doa(x, plan.fs, head, truth.shape[0], study.steering_method, grid,
                           vote_frame_s=study.steering_vote_frame_s)
        row, looks[s.index] = _estimate_row(s, est, truth, study.steering_method)
        rows.append(row)
        if progress is not None:
            progress.update(1)
    return looks, pd.DataFrame.from_records(rows, columns=list(DOA_COLUMNS))


def steered_plan(plan: StudyPlan, looks: dict | None) -> StudyPlan:
    """``plan`` with every scene's look replaced by ``looks[index]`` (None: as is)."""
    if looks is None:
        return plan
    return replace(plan, scenes=[replace(s, look=looks[s.index]) for s in plan.scenes])
