"""LOCATA-style tasks over realisations, with LOCATA's measures, intervals and model
mismatch.

Each task (:mod:`sim.locata.tasks`) runs over ``realisations`` independent draws
(:func:`realisation_scenario`): the speech material and the diffuse tail (the
scenario's seed derived per realisation, :func:`sim.scenario.derive_seed`) and the
talkers' positions (each talker's azimuth moved by a uniform draw within
:data:`AZIMUTH_JITTER_DEG`, its distance within :data:`DISTANCE_JITTER_M`). The
tracks of every method are scored with LOCATA's measures (:mod:`sim.localize.locata`:
probability of detection, false-alarm rate, track latency, swap and fragmentation
rates, azimuth and elevation errors, OSPA with c = 30 deg and p = 1 and 5, the 30-deg
azimuth gate), and every measure is reported as the mean over the realisations with
its 95 % Student t interval (:func:`sim.stats.mean_interval`: it covers the mean over
new draws of speech, tail and positions).

Model mismatch (:data:`MISMATCHES`): the room renders with a perturbed head -- every
microphone moved along the surface by a random 2 mm (rms), the sphere's radius 3 mm
larger or smaller, or a KEMAR-like ear offset (every microphone 15 mm back and 10 mm
down along the surface, where a mannequin's ear canals sit against a centred sphere)
-- while every head-related localiser keeps the nominal head; the size of each
mismatch (rms microphone displacement, mm) goes in the table beside the errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from sim.geometry import Directions
from sim.head.sphere import RigidSphereHead
from sim.localize.locata import FrameTracks, locata_measures
from sim.locata.tasks import active_sources, render_task
from sim.scenario import derive_seed
from sim.scene import build_head
from sim.signals.perturb import perturb_mic_positions
from sim.stats import mean_interval

__all__ = ["AZIMUTH_JITTER_DEG", "DISTANCE_JITTER_M", "MISMATCHES", "Mismatch",
           "realisation_scenario", "mismatched_head", "locata_rows", "interval_table",
           "run_task"]

#: A realisation moves each talker's azimuth by at most this, deg (uniform).
AZIMUTH_JITTER_DEG = 10.0
#: ... and its distance by at most this, m (uniform).
DISTANCE_JITTER_M = 0.05
#: Measures of :func:`locata_rows` (summary keys of :class:`LocataMeasures`).
MEASURES = ("probability_of_detection", "false_alarm_rate_hz", "track_latency_s",
            "swap_rate_hz", "fragmentation_rate_hz", "azimuth_error_deg", "theta_error_deg",
            "ospa_p1_deg", "ospa_p5_deg")


@dataclass(frozen=True)
class Mismatch:
    """A head the room renders with, against the nominal head of the localisers."""

    name: str
    position_rms_m: float = 0.0          # random tangential displacement, rms
    radius_change_m: float = 0.0
    ear_offset_m: tuple = (0.0, 0.0)     # (back, down) along the surface


#: The mismatches measured (``none``: the nominal head renders too).
MISMATCHES = (Mismatch("none"), Mismatch("positions_2mm", position_rms_m=0.002),
              Mismatch("radius_+3mm", radius_change_m=0.003),
              Mismatch("radius_-3mm", radius_change_m=-0.003),
              Mismatch("ear_offset_kemar", ear_offset_m=(0.015, 0.010)))


def realisation_scenario(scenario, r: int):
    """Realisation ``r`` of a task scenario (0: the scenario itself)."""
    if r == 0:
        return scenario
    seed = derive_seed(scenario.seed, "realisation", r)
    rng = np.random.default_rng(seed)
    srcs = []
    for s in scenario.sources:
        upd = {}
        if getattr(s, "azimuth_deg", None) is not None:
            upd["azimuth_deg"] = float(s.azimuth_deg + rng.uniform(-1, 1) * AZIMUTH_JITTER_DEG)
        if getattr(s, "distance_m", None) is not None:
            upd["distance_m"] = float(s.distance_m + rng.uniform(-1, 1) * DISTANCE_JITTER_M)
        srcs.append(s.model_copy(update=upd))
    return scenario.model_copy(update={"seed": int(seed), "sources": srcs})


def _moved(head: RigidSphereHead, back_m: float, down_m: float) -> RigidSphereHead:
    u = head.mic_directions.vectors * head.radius
    # the head faces +y: back is -y, down is -z; along the surface, renormalised
    moved = u + np.array([0.0, -back_m, -down_m])
    moved *= head.radius / np.linalg.norm(moved, axis=1, keepdims=True)
    return RigidSphereHead(head.radius, Directions.from_vectors(moved), head.source_distance,
                           head.c)


def mismatched_head(head, mismatch: Mismatch, seed: int):
    """``(head the room renders with, rms microphone displacement in m)``."""
    if mismatch.name == "none":
        return head, 0.0
    if not isinstance(head, RigidSphereHead):
        raise ValueError(f"model mismatch needs a rigid-sphere head, got "
                         f"{type(head).__name__}")
    out = head
    if mismatch.position_rms_m:
        out = perturb_mic_positions(out, mismatch.position_rms_m / np.sqrt(2.0), seed)
    if mismatch.radius_change_m:
        out = RigidSphereHead(out.radius + mismatch.radius_change_m, out.mic_directions,
                              out.source_distance, out.c)
    if any(mismatch.ear_offset_m):
        out = _moved(out, *mismatch.ear_offset_m)
    d = out.mic_positions_m - head.mic_positions_m
    return out, float(np.sqrt(np.mean(np.sum(d ** 2, axis=1))))


def locata_rows(render, tracking: pd.DataFrame, cfg) -> list[dict]:
    """LOCATA's measures of every method's tracks (``tracking``, as
    :func:`sim.locata.tasks.score_task` writes it) on a rendered task: one dict per
    method."""
    names = list(render.task.sources)
    rows = []
    for method, g in tracking.groupby("method", sort=False):
        times = np.sort(g.frame_s.unique())
        truth = {n: render.truth(n, times) for n in names}
        act = active_sources(render, times, cfg.frame_s, cfg.activity_threshold_db)
        frames = []
        for t in times:
            f = g[(g.frame_s == t) & (g.track_id >= 0)]
            frames.append(FrameTracks(tuple(f.track_id), f.azimuth_deg.to_numpy(),
                                      f.theta_deg.to_numpy()))
        m = locata_measures(times, np.column_stack([truth[n].azimuth_deg for n in names]),
                            np.column_stack([truth[n].theta_deg for n in names]),
                            np.column_stack([act[n] for n in names]), frames)
        rows.append(dict(task=render.task.task, method=method, **m.summary()))
    return rows


def interval_table(rows: pd.DataFrame, keys=("task", "method", "mismatch")) -> pd.DataFrame:
    """Per ``keys``: every measure's mean over the realisations with its 95 % t
    interval (``<measure>``, ``<measure>_ci95_low``, ``<measure>_ci95_high``) and the
    number of realisations."""
    keys = [k for k in keys if k in rows]
    out = []
    for key, g in rows.groupby(keys, sort=False):
        r = dict(zip(keys, key if isinstance(key, tuple) else (key,)))
        r["realisations"] = int(g.realisation.nunique())
        if "mismatch_rms_mm" in g:
            r["mismatch_rms_mm"] = float(g.mismatch_rms_mm.mean())
        for m in MEASURES:
            v = g[m].to_numpy(float)
            iv = mean_interval(v[np.isfinite(v)])
            r[m], r[f"{m}_ci95_low"], r[f"{m}_ci95_high"] = iv.estimate, iv.low, iv.high
        out.append(r)
    return pd.DataFrame(out)


def run_task(scenario, task, score, realisations: int, mismatches=MISMATCHES,
             progress=None, first=None, save=None, done=None) -> pd.DataFrame:
    """LOCATA's measures of ``task`` per realisation and mismatch, one row each per
    method; ``score(render) -> (doa, tracking)`` (:func:`sim.locata.tasks.score_task`
    with the section's settings); ``first``: ``(render, tracking)`` of realisation 0
    without mismatch, already computed; ``save``: a CSV path rewritten after every
    render (an interrupted run keeps its finished rows); ``done``: the rows of an
    interrupted run of the same task, scenario and code (that ``save`` file read back):
    the (realisation, mismatch) pairs it holds are kept, not rendered again."""
    rows, have = [], set()
    if done is not None and len(done):
        rows = done.to_dict("records")
        have = {(int(r), str(m)) for r, m in zip(done.realisation, done.mismatch)}
    nominal = build_head(scenario)
    for r in range(int(realisations)):
        sc = realisation_scenario(scenario, r)
        for mm in mismatches:
            if (r, mm.name) in have:
                continue
            head, rms = mismatched_head(nominal, mm, derive_seed(sc.seed, "mismatch", mm.name))
            if first is not None and r == 0 and mm.name == "none":
                render, trk = first
            else:
                render = render_task(sc, task, room_head=None if mm.name == "none" else head)
                _, trk = score(render)
            for row in locata_rows(render, trk, scenario.localization):
                rows.append(dict(row, realisation=r, mismatch=mm.name,
                                 mismatch_rms_mm=1e3 * rms,
                                 duration_s=float(scenario.localization.duration_s)))
            if save is not None:
                pd.DataFrame(rows).to_csv(save, index=False, float_format="%.5f")
            if progress is not None:
                progress(task.task, r, mm.name)
    return pd.DataFrame(rows)
