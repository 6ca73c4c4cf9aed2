"""Interpolation between solved frequencies (sim.head.freq_interp) and the tabulated head
(sim.head.tabulated), checked against the rigid-sphere series (the analytic head) and,
for the BEM head, against direct solves."""

import numpy as np
import pytest

from sim.cache import Cache
from sim.geometry import Directions, fibonacci_grid, sphere_grid
from sim.head.freq_interp import grid_nodes, interpolate, stencil
from sim.head.sphere import RigidSphereHead
from sim.head.tabulated import TabulatedHead

RADIUS = 0.0582
MIC_DIRS = Directions.from_degrees([90, 0, 200, 135, 270], [90, 90, 60, 150, 100])


def error_db(h, ref):
    return 10 * np.log10(np.sum(np.abs(h - ref) ** 2) / np.sum(np.abs(ref) ** 2))


@pytest.mark.parametrize("order", [2, 4, 6])
@pytest.mark.parametrize("static_limit", [True, False])
def test_stencil_reproduces_polynomials_of_its_degree(order, static_limit):
    rng = np.random.default_rng(3)
    f = rng.uniform(0, 2000, 50)
    nodes = grid_nodes(2000, (125.0, 1000.0, 250.0), order)          # non-uniform too
    idx, w = stencil(f, nodes, order, static_limit)
    assert np.allclose(w.sum(axis=1), 1.0)
    if not static_limit:
        assert idx.min() >= 1                       # no point at or below 0
    coef = rng.normal(size=order)                   # degree order - 1
    poly = np.polynomial.Polynomial(coef)
    x = np.sign(idx) * np.concatenate([[0.0], nodes])[np.abs(idx)]
    est = np.sum(w * poly(x / 1000.0), axis=1)
    assert np.allclose(est, poly(f / 1000.0), rtol=1e-9, atol=1e-9)


def test_stencil_is_exact_on_grid_points_and_refuses_odd_orders():
    nodes = grid_nodes(2000, (125.0, 1000.0, 250.0), 4)
    assert np.array_equal(nodes[:10], [125, 250, 375, 500, 625, 750, 875, 1000, 1250, 1500])
    assert nodes[-1] >= 2000 + 2 * 250                     # a full stencil above 2 kHz
    idx, w = stencil([0.0, 250.0, 1500.0], nodes, 4, False)
    assert list(idx[0]) == [1, 2, 3, 4]                    # 0 Hz, one-sided
    for i, k in enumerate([2, 10]):                        # 250 Hz: node 2; 1500: node 10
        assert w[i + 1][list(idx[i + 1]).index(k)] == 1.0 and nodes[k - 1] in (250, 1500)
    with pytest.raises(ValueError, match="even"):
        stencil([1.0], nodes, 3)


@pytest.mark.parametrize("distance, step, order, bound_db", [
    (None, 125.0, 4, -75.0),       # measured -82.8 dB (max over 31.25..1750 Hz)
    (None, 125.0, 6, -95.0),       # measured -102.9 dB
    (None, 250.0, 4, -55.0),       # measured -59.8 dB
    (1.1, 125.0, 4, -52.0),        # measured -57.0 dB (at 31.25 Hz: extrapolated to 0)
    (1.1, 125.0, 6, -60.0),        # measured -66.2 dB
])
def test_interpolated_sphere_series_against_direct(distance, step, order, bound_db):
    """The method on the analytic head (the default head's sphere and microphones):
    values at the multiples of ``step`` only, the rest interpolated, against the series
    at every 31.25 Hz up to 1750 Hz."""
    import dataclasses

    from sim.head import default_head

    head = dataclasses.replace(default_head(), source_distance=distance)
    dirs = fibonacci_grid(100)
    f = 31.25 * np.arange(1, 57)
    nodes = step * np.arange(1, int(2000 / step) + 1)
    est = interpolate(f, nodes, order, lambda fk: head.transfer([fk], dirs)[0],
                      (dirs.n, head.n_mics), static_limit=distance is None)
    ref = head.transfer(f, dirs)
    errs = [error_db(e, x) for e, x in zip(est, ref)]
    assert max(errs) < bound_db, max(errs)


def test_grid_points_are_reproduced_and_zero_is_one_for_plane_waves():
    head = RigidSphereHead(RADIUS, MIC_DIRS)
    dirs = fibonacci_grid(7)
    f = [0.0, 250.0, 1000.0]
    est = interpolate(f, grid_nodes(1000, (125.0, 500.0, 250.0), 4), 4,
                      lambda fk: head.transfer([fk], dirs)[0], (7, 5))
    assert np.array_equal(est[0], np.ones((7, 5)))
    assert np.allclose(est[1:], head.transfer(f[1:], dirs), rtol=1e-9, atol=0)   # the series truncates per call


# ----------------------------------------------------------------------- the table
def test_table_reproduces_the_head_on_its_grid_and_bins(tmp_path):
    head = RigidSphereHead(RADIUS, MIC_DIRS, source_distance=1.1)
    grid = sphere_grid(30)
    table = TabulatedHead(head, fs=16000, n_taps=256, directions=grid, cache=Cache(tmp_path))
    f = np.fft.rfftfreq(256, 1 / 16000)[:-1]            # Nyquist: real part only
    got, want = table.transfer(f, grid), head.transfer(f, grid)
    assert np.max(np.abs(got - want)) < 1e-9 * np.max(np.abs(want))
    # between the bins: the 256-tap response's own interpolation; the sphere's response
    # fits in 16 ms, so the error is small (measured -52 dB at 15.6 Hz spacing)
    f2 = 15.625 * np.arange(1, 256)
    assert error_db(table.transfer(f2, grid), head.transfer(f2, grid)) < -45
    assert "tabulated on 62 directions" in table.describe()


def test_table_off_grid_takes_the_nearest_and_comes_from_the_cache(tmp_path, monkeypatch):
    head = RigidSphereHead(RADIUS, MIC_DIRS)
    grid = sphere_grid(30)
    table = TabulatedHead(head, n_taps=64, directions=grid, cache=Cache(tmp_path))
    near = Directions.from_degrees([91.0], [89.0])          # 1.4 deg from (90, 90)
    on = Directions.from_degrees([90.0], [90.0])
    assert np.array_equal(table.transfer([500.0], near), table.transfer([500.0], on))

    def fail(*a, **k):
        raise AssertionError("tabulated again")

    monkeypatch.setattr(RigidSphereHead, "transfer", fail)   # the table is in the cache
    again = TabulatedHead(head, n_taps=64, directions=grid, cache=Cache(tmp_path))
    assert np.array_equal(again.transfer([500.0], on), table.transfer([500.0], on))
    with pytest.raises(ValueError, match="Nyquist"):
        table.transfer([9000.0], on)
