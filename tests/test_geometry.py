"""Conventions and grids of sim.geometry."""

import numpy as np
import pytest
from scipy.special import sph_harm_y

from sim.geometry import (
    FRONT,
    Directions,
    fibonacci_grid,
    from_degrees,
    from_sofa,
    from_vectors,
    great_circle_angle,
    ring_grid,
    rotation_matrix,
    sphere_grid,
)


def test_sphere_grid_size_and_poles():
    g = sphere_grid()
    assert g.n == 2522 == 72 * 35 + 2
    th = g.theta_deg
    assert np.sum(np.isclose(th, 0.0)) == 1 and np.sum(np.isclose(th, 180.0)) == 1
    # no duplicate directions
    v = np.round(g.vectors, 9)
    assert np.unique(v, axis=0).shape[0] == g.n


def test_sphere_grid_weights():
    g = sphere_grid()
    assert np.isclose(g.weights.sum(), 4 * np.pi, rtol=1e-12)
    i = np.sum(g.weights * np.cos(g.theta) ** 2)
    assert abs(i - 4 * np.pi / 3) < 0.005 * 4 * np.pi / 3
    assert sphere_grid(10.0).n == 36 * 17 + 2


def test_sphere_grid_spherical_harmonics_orthonormal():
    g = sphere_grid()
    pairs = [(0, 0), (1, -1), (1, 0), (2, 1), (3, -2), (4, 3)]
    Y = np.stack([sph_harm_y(n, m, g.theta, g.phi) for n, m in pairs], axis=1)  # (M, K)
    gram = (Y.conj().T * g.weights) @ Y
    np.testing.assert_allclose(gram, np.eye(len(pairs)), atol=1e-3)
    # non-constant harmonics integrate to ~0
    np.testing.assert_allclose(g.weights @ Y[:, 1:], 0.0, atol=1e-3)


def test_ring_grid():
    r = ring_grid()
    assert r.n == 72
    np.testing.assert_allclose(r.theta_deg, 90.0)
    np.testing.assert_allclose(np.diff(r.azimuth_deg), 5.0)
    assert np.isclose(r.weights.sum(), 2 * np.pi)
    np.testing.assert_allclose(ring_grid(60.0, 10.0).theta_deg, 60.0)
    assert ring_grid(60.0, 10.0).n == 36


def test_fibonacci_grid():
    g = fibonacci_grid(400)
    assert g.n == 400 and np.isclose(g.weights.sum(), 4 * np.pi)
    assert abs(np.mean(g.vectors[:, 2])) < 1e-2


def test_sofa_conversion():
    d = from_sofa([0.0, 90.0, 0.0, 270.0], [0.0, 0.0, 30.0, -45.0])
    np.testing.assert_allclose(d.azimuth_deg, [90.0, 180.0, 90.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(d.theta_deg, [90.0, 90.0, 60.0, 135.0], atol=1e-12)
    # SOFA az 0 (straight ahead) is the face +y; az 90 is the left ear side -x
    np.testing.assert_allclose(d.vectors[0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(d.vectors[1], [-1, 0, 0], atol=1e-12)
    rng = np.random.default_rng(0)
    az, el = rng.uniform(0, 360, 50), rng.uniform(-89, 89, 50)
    az2, el2 = Directions.from_sofa(az, el).to_sofa()
    np.testing.assert_allclose(az2, az, atol=1e-9)
    np.testing.assert_allclose(el2, el, atol=1e-9)
    with pytest.raises(ValueError, match="elevation"):
        from_sofa([0.0], [95.0])


def test_vectors_and_front():
    np.testing.assert_allclose(FRONT.vectors, [[0, 1, 0]], atol=1e-15)
    d = from_vectors([[0, 0, 2], [0, 0, -1], [-3, 0, 0]])
    np.testing.assert_allclose(d.theta_deg, [0, 180, 90], atol=1e-12)
    assert np.isclose(d.azimuth_deg[2], 180.0)
    with pytest.raises(ValueError, match="zero vector"):
        from_vectors([[0, 0, 0]])


def test_great_circle_angle():
    a = from_degrees([0, 90], [90, 90])
    b = from_degrees([0, 180, 0], [90, 90, 0])
    ang = np.rad2deg(great_circle_angle(a, b))
    np.testing.assert_allclose(ang, [[0, 180, 90], [90, 90, 90]], atol=1e-6)
    assert a.angle_to(b).shape == (2, 3)
    np.testing.assert_array_equal(b.nearest(from_degrees([170.0], [80.0])), [1])


def test_rotation_matrix():
    r = rotation_matrix(np.deg2rad(90.0))
    np.testing.assert_allclose(r @ [0, 1, 0], [-1, 0, 0], atol=1e-12)  # face turns left
    np.testing.assert_allclose(rotation_matrix(0, np.deg2rad(30)) @ [0, 1, 0],
                               [0, np.cos(np.pi / 6), np.sin(np.pi / 6)], atol=1e-12)
    for angles in [(0.3, -1.2, 2.0), (3.0, 0.5, -0.7)]:
        m = rotation_matrix(*angles)
        np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(m), 1.0)


def test_from_degrees_alias():
    a = from_degrees([10, 20], [30, 40])
    b = Directions.from_degrees([10, 20], [30, 40])
    np.testing.assert_array_equal(a.phi, b.phi)
    np.testing.assert_array_equal(a.theta, b.theta)
    np.testing.assert_allclose(a.phi, np.deg2rad([10, 20]))


def test_subset_keeps_weights():
    g = sphere_grid(30.0)
    s = g[2:5]
    assert s.n == 3 and np.array_equal(s.weights, g.weights[2:5])
    assert len(g[0]) == 1


def test_errors():
    with pytest.raises(ValueError, match="theta"):
        Directions.from_degrees([0.0], [190.0])
    with pytest.raises(ValueError, match="theta"):
        Directions(np.zeros(1), np.array([-0.1]))
    with pytest.raises(ValueError, match="same length"):
        Directions.from_degrees([0.0, 10.0], [90.0])
    with pytest.raises(ValueError, match="whole steps"):
        sphere_grid(7.0)
    with pytest.raises(ValueError, match="whole steps"):
        ring_grid(90.0, 7.0)
    with pytest.raises(ValueError, match="positive"):
        sphere_grid(0.0)
    with pytest.raises(ValueError, match="theta_deg"):
        ring_grid(200.0)
    with pytest.raises(ValueError, match="one entry per direction"):
        Directions.from_degrees([0.0, 1.0], [90.0, 90.0], weights=[1.0])
    with pytest.raises(ValueError, match="finite"):
        Directions.from_degrees([np.nan], [90.0])
