"""The tracker (sim.localize.tracking): a constant-velocity talker, birth and death of
tracks, two talkers crossing paths far apart, bad parameters."""

from __future__ import annotations

import numpy as np
import pytest

from sim.geometry import Directions
from sim.localize.refine import tangent_basis
from sim.localize.tracking import TrackerConfig, track_directions

NOISE_DEG = 3.0


def noisy(vectors, seed, noise_deg=NOISE_DEG):
    """Unit vectors perturbed by isotropic tangent-plane noise of ``noise_deg`` per axis."""
    rng = np.random.default_rng(seed)
    out = []
    for u in vectors:
        e1, e2 = tangent_basis(u)
        z = u + np.deg2rad(noise_deg) * (rng.standard_normal() * e1 + rng.standard_normal() * e2)
        out.append((z / np.linalg.norm(z))[None])
    return out


def errors_deg(points, truth):
    return np.array([np.rad2deg(np.arccos(np.clip(p.vector @ truth[p.frame], -1, 1)))
                     for p in points])


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_follows_a_constant_velocity_track(seed):
    """20 deg/s in azimuth and -2 deg/s in theta, 10 frames/s, 3 deg noise per axis
    (3.2-4.0 deg mean measurement error after the first second): the track's mean
    error is 2.1-2.8 deg there, 0.65-0.70 of the measurements' (measured, seeds 1-3)."""
    t = np.arange(0.0, 6.0, 0.1)
    truth = Directions.from_degrees(30 + 20 * t, 90 - 2 * t).vectors
    meas = noisy(truth, seed)
    points = track_directions(t, meas)
    assert {p.track_id for p in points} == {0}
    assert [p.frame for p in points] == list(range(1, t.size))   # confirmed at frame 1
    err = errors_deg(points, truth)
    settled = np.array([p.time_s >= 1.0 for p in points])
    m_err = errors_deg([type(points[0])(k, 0.0, 0, m[0]) for k, m in enumerate(meas)], truth)
    assert err[settled].mean() < 3.0
    assert err[settled].mean() < 0.75 * m_err[t >= 1.0].mean()


def test_births_and_deaths():
    """A talker that stops for 1 s (no measurements) loses its track after max_misses
    frames; when it returns 90 deg away a new track is born and confirmed."""
    t = np.arange(0.0, 4.0, 0.1)
    a = Directions.from_degrees([40.0], [90.0]).vectors[0]
    b = Directions.from_degrees([130.0], [90.0]).vectors[0]
    meas = [a[None] if tk < 1.5 else (np.zeros((0, 3)) if tk < 2.5 else b[None]) for tk in t]
    cfg = TrackerConfig(max_misses=3)
    points = track_directions(t, meas, cfg)
    ids = {p.track_id for p in points}
    assert ids == {0, 1}
    last0 = max(p.time_s for p in points if p.track_id == 0)
    first1 = min(p.time_s for p in points if p.track_id == 1)
    assert 1.5 < last0 < 1.5 + 0.1 * cfg.max_misses          # coasts, then dies
    assert 2.5 < first1 <= 2.6 + 1e-9                         # confirmed on its 2nd frame
    b_pts = [p for p in points if p.track_id == 1]
    assert np.rad2deg(np.arccos(np.clip(b_pts[-1].vector @ b, -1, 1))) < 1e-6


def test_two_talkers_keep_their_tracks():
    """Two talkers moving apart, measurements in random order: two tracks, each with
    its talker all along (mean errors measured 2.9 and 2.6 deg)."""
    t = np.arange(0.0, 5.0, 0.1)
    u = Directions.from_degrees(60 + 10 * t, np.full(t.size, 90.0)).vectors
    v = Directions.from_degrees(200 - 10 * t, np.full(t.size, 80.0)).vectors
    mu, mv = noisy(u, 4), noisy(v, 5)
    meas = [np.vstack([b, a]) if k % 2 else np.vstack([a, b])      # order carries nothing
            for k, (a, b) in enumerate(zip(mu, mv))]
    points = track_directions(t, meas)
    assert {p.track_id for p in points} == {0, 1}
    for tid, truth in ((0, u), (1, v)):
        pts = [p for p in points if p.track_id == tid]
        assert len(pts) == t.size - 1
        assert errors_deg(pts, truth).mean() < 3.2


def test_bad_parameters():
    with pytest.raises(ValueError, match="tracker gate_deg must be finite and > 0"):
        TrackerConfig(gate_deg=0.0)
    with pytest.raises(ValueError, match="tracker max_misses must be an integer >= 1"):
        TrackerConfig(max_misses=0)
    with pytest.raises(ValueError, match="frame times must be strictly increasing"):
        track_directions([0.0, 0.0], [np.zeros((0, 3))] * 2)
    with pytest.raises(ValueError, match="one measurement set per frame time"):
        track_directions([0.0, 0.1], [np.zeros((0, 3))])
