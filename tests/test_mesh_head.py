"""The BEM head (sim.head.MeshHead): refusals, and the solution against independent
references -- the rigid-sphere series, a direct (non-reciprocal) bempp solve, bempp's
potential operators, the static limit, refinement.

The solving tests use coarse icospheres (162 and 642 vertices) at a few low
frequencies; the first solve in a process compiles bempp's OpenCL kernels."""

import os

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")

from sim.cache import Cache, head_fingerprint  # noqa: E402
from sim.geometry import Directions, fibonacci_grid  # noqa: E402
from sim.head.mesh import MeshHead  # noqa: E402
from sim.head.mesh_geometry import closest_points  # noqa: E402
from sim.head.sphere import RigidSphereHead  # noqa: E402

RADIUS = 0.06
MIC_DIRS = Directions.from_degrees([90, 0, 200, 135], [90, 90, 60, 150])


def sphere_mesh(sub=2, radius=RADIUS):
    return trimesh.creation.icosphere(subdivisions=sub, radius=radius)


def mics(radius=RADIUS):
    return radius * MIC_DIRS.vectors


def error_db(h, ref):
    """Error energy over reference energy, dB (all directions and microphones)."""
    return 10 * np.log10(np.sum(np.abs(h - ref) ** 2) / np.sum(np.abs(ref) ** 2))


# ------------------------------------------------------------------- refusals (no solve)
def one_line(exc):
    msg = str(exc.value)
    assert "\n" not in msg and msg
    return msg


def test_open_mesh_refused_in_one_line():
    m = sphere_mesh()
    m.update_faces(np.arange(len(m.faces)) != 5)
    with pytest.raises(ValueError) as exc:
        MeshHead(m, mics())
    assert "not watertight" in one_line(exc) and "3 open edges" in one_line(exc)


def test_inconsistent_winding_refused():
    m = sphere_mesh()
    f = m.faces.copy()
    f[:7] = f[:7, ::-1]
    with pytest.raises(ValueError) as exc:
        MeshHead(trimesh.Trimesh(m.vertices, f, process=False), mics())
    assert "consistently oriented" in one_line(exc)


def test_millimetre_mesh_refused():
    with pytest.raises(ValueError) as exc:
        MeshHead(sphere_mesh(radius=60.0), mics(60.0))
    assert "millimetres" in one_line(exc)


def test_far_microphone_refused_by_index():
    pos = mics()
    pos[2] *= 1.2                                   # 12 mm off the surface
    with pytest.raises(ValueError) as exc:
        MeshHead(sphere_mesh(), pos)
    msg = one_line(exc)
    assert "microphone 2" in msg and "5 mm" in msg


def test_missing_file_refused(tmp_path):
    with pytest.raises(ValueError) as exc:
        MeshHead(tmp_path / "head.stl", mics())
    assert "file not found" in one_line(exc)


def test_inward_normals_turned_out_and_displacements_reported():
    m = sphere_mesh()
    m.invert()
    head = MeshHead(m, mics() * 1.001)
    assert trimesh.Trimesh(head.vertices, head.faces).volume > 0
    # the facets lie inside the sphere: each microphone moves 0.06 mm plus up to the
    # sagitta of a 320-face icosphere (about 1.5 mm)
    assert np.all(head.mics.displacement_m > 5e-5) and np.all(head.mics.displacement_m < 2e-3)
    assert "microphone 3: moved" in head.mics.report()


def test_fmax_over_memory_refused_before_solving():
    head = MeshHead(sphere_mesh(), mics(), max_memory_bytes=int(2e8))
    head.check_fmax(2000.0)                             # band 0: 162 vertices
    with pytest.raises(ValueError) as exc:
        head.check_fmax(20000.0)
    msg = one_line(exc)
    assert "HEADROOM_BEM_MEMORY" in msg and "lower fmax" in msg


def test_band_sizes_and_elements_per_wavelength():
    head = MeshHead(sphere_mesh(), mics())
    for b in (1, 2):
        v, f = head.band_mesh(b)
        assert (len(v), len(f)) == head.band_size(b)
    for f_hz in (100.0, 3000.0, 7000.0, 15000.0):
        b = head.band_of(f_hz)
        edge = head.edge_m / 2 ** b
        assert 343.0 / f_hz / edge >= 6 * (1 - 1e-9) * 343.0 / head.c
        assert b == 0 or 343.0 / f_hz / (2 * edge) < 6 * 343.0 / head.c
    assert head.band_top_hz(0) == pytest.approx(head.c / (6 * head.edge_m))


def test_fingerprint_needs_no_solve():
    head = MeshHead(sphere_mesh(), mics(), cache=Cache(enabled=False))
    fp = head_fingerprint(head)
    moved = MeshHead(sphere_mesh(), mics() * 0.999, cache=Cache(enabled=False))
    assert fp == head.content_fingerprint() != head_fingerprint(moved)


def test_closest_points_against_sampling():
    rng = np.random.default_rng(3)
    tri = rng.normal(size=(20, 3, 3))
    pts = rng.normal(size=(10, 3)) * 2
    _, d, _, bary = closest_points(tri, pts)
    u = rng.random((40000, 2))
    u = np.where(u.sum(1, keepdims=True) > 1, 1 - u, u)
    samples = tri[:, None, 0] + u[None, :, :1] * (tri[:, None, 1] - tri[:, None, 0]) \
        + u[None, :, 1:] * (tri[:, None, 2] - tri[:, None, 0])
    sampled = np.min(np.linalg.norm(samples[None] - pts[:, None, None], axis=3), axis=(1, 2))
    assert np.all(d <= sampled + 1e-12) and np.all(sampled - d < 0.02)
    assert np.all(bary >= -1e-12) and np.allclose(bary.sum(1), 1)


# ------------------------------------------------------------------------- solutions
@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return Cache(tmp_path_factory.mktemp("bem_cache"))


@pytest.fixture(scope="module")
def coarse(cache):
    pytest.importorskip("bempp_cl")
    return MeshHead(sphere_mesh(2), mics(), cache=cache, freq_grid_hz=None)   # direct


@pytest.mark.slow
def test_sphere_series_and_refinement(coarse, cache):
    """320 and 1280 faces against the series: measured -49 / -58 dB at 300 Hz and
    -39 / -49 dB at 1000 Hz (plane waves, 100 directions); refinement gains >= 6 dB."""
    fine = MeshHead(sphere_mesh(3), mics(), cache=cache, freq_grid_hz=None)
    ref = RigidSphereHead(RADIUS, MIC_DIRS)
    dirs = fibonacci_grid(100)
    f = [300.0, 1000.0]
    e_coarse = [error_db(h, r) for h, r in zip(coarse.transfer(f, dirs), ref.transfer(f, dirs))]
    e_fine = [error_db(h, r) for h, r in zip(fine.transfer(f, dirs), ref.transfer(f, dirs))]
    assert max(e_coarse) < -30 and max(e_fine) < -40
    assert all(a - b > 6 for a, b in zip(e_coarse, e_fine))          # convergence


@pytest.mark.slow
def test_error_against_elements_per_wavelength(coarse):
    """The 320-triangle icosphere (longest edge 18.9 mm at r = 58.2 mm) at 24, 12 and 6
    elements per wavelength measured -41.1, -36.2 and -28.5 dB (12 microphones, 200
    directions); here r = 60 mm and 4 microphones, 12 and 6."""
    ref = RigidSphereHead(RADIUS, MIC_DIRS)
    dirs = fibonacci_grid(100)
    f = [coarse.c / (epw * coarse.edge_m) for epw in (12.0, 6.0)]
    assert all(coarse.band_of(x) == 0 for x in f)
    e12, e6 = (error_db(h, r) for h, r in zip(coarse.transfer(f, dirs), ref.transfer(f, dirs)))
    assert e12 < -32 and e6 < -24 and e12 < e6 - 4


@pytest.mark.slow
def test_point_source_against_series(coarse):
    ref = RigidSphereHead(RADIUS, MIC_DIRS, source_distance=0.3)
    dirs = fibonacci_grid(50)
    h = coarse.transfer([300.0], dirs, distance=0.3)
    assert error_db(h, ref.transfer([300.0], dirs)) < -40
    # distance inf per entry is a plane wave
    mixed = coarse.transfer([300.0], dirs, distance=np.where(np.arange(50) < 25, 0.3, np.inf))
    plane = coarse.transfer([300.0], dirs)
    assert np.allclose(mixed[:, 25:], plane[:, 25:]) and np.allclose(mixed[:, :25], h[:, :25])


@pytest.mark.slow
def test_low_frequency_limit(coarse):
    """H -> 1 as f -> 0, linearly in k a (the series: H = 1 + 1.5 i k a cos + O((ka)^2));
    f = 0 is exactly 1."""
    dirs = fibonacci_grid(20)
    h = coarse.transfer([0.0, 5.0, 20.0], dirs)
    assert np.array_equal(h[0], np.ones_like(h[0]))
    dev = [np.max(np.abs(h[i] - 1)) for i in (1, 2)]
    ka = [2 * np.pi * f * RADIUS / coarse.c for f in (5.0, 20.0)]
    assert all(d < 1.6 * x for d, x in zip(dev, ka))
    assert 0.2 < dev[0] / dev[1] < 0.3                  # 5 Hz vs 20 Hz: a quarter


@pytest.mark.slow
def test_reciprocity_against_direct_solve(coarse):
    """The adjoint (source at the microphone) result equals a direct solve with the
    source at the far point and the pressure read at the microphone -- bempp's own
    right-hand side projection and its GMRES, not this package's quadrature."""
    import bempp_cl.api as bempp
    from bempp_cl.api.operators.boundary import helmholtz, sparse

    f_hz, y = 500.0, np.array([0.1, 0.25, -0.05])
    r = np.linalg.norm(y)
    h = coarse.transfer([f_hz], Directions.from_vectors(y[None]), distance=r)[0, 0]
    k = 2 * np.pi * f_hz / coarse.c
    grid = bempp.Grid(coarse.vertices.T.copy(), coarse.faces.T.astype("uint32").copy())
    space = bempp.function_space(grid, "P", 1)
    lhs = (0.5 * sparse.identity(space, space, space)
           - helmholtz.double_layer(space, space, space, k)
           + (1j / k) * helmholtz.hypersingular(space, space, space, k))
    g0 = np.exp(1j * k * r) / (4 * np.pi * r)

    @bempp.complex_callable
    def data(x, n, domain_index, result):
        d = x - y
        R = np.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        u = np.exp(1j * k * R) / (4 * np.pi * R)
        dudn = u * (1j * k - 1 / R) * (d[0] * n[0] + d[1] * n[1] + d[2] * n[2]) / R
        result[0] = (u + (1j / k) * dudn) / g0

    rhs = bempp.GridFunction(space, fun=data)
    sol, info = bempp.linalg.gmres(lhs, rhs, tol=1e-10)
    assert info == 0
    coeffs = sol.coefficients
    v2d = np.empty(len(coarse.vertices), int)
    v2d[grid.elements.T.ravel()] = space.local2global.ravel()
    direct = np.array([sum(b * coeffs[v2d[coarse.faces[t, i]]] for i, b in enumerate(bary))
                       for t, bary in zip(coarse.mics.triangle, coarse.mics.bary)])
    assert np.allclose(h, np.conj(direct), rtol=2e-4, atol=0)


@pytest.mark.slow
def test_surface_integral_equals_bempp_potentials(coarse):
    """field_from_densities (degree-4 rule) against bempp's far-field and potential
    operators applied to the same densities."""
    import bempp_cl.api as bempp
    from bempp_cl.api.operators.far_field import helmholtz as ff
    from bempp_cl.api.operators.potential import helmholtz as pot

    from sim.head.bem_solve import field_from_densities

    f_hz = 700.0
    k = 2 * np.pi * f_hz / coarse.c
    _, z = coarse.densities(f_hz)
    dirs = fibonacci_grid(12).vectors
    grid = bempp.Grid(coarse.vertices.T.copy(), coarse.faces.T.astype("uint32").copy())
    space = bempp.function_space(grid, "P", 1)
    v2d = np.empty(len(coarse.vertices), int)
    v2d[grid.elements.T.ravel()] = space.local2global.ravel()
    coeffs = np.empty_like(z)
    coeffs[v2d] = z
    r = 0.4
    far = np.empty((12, coarse.n_mics), complex)
    near = np.empty_like(far)
    for m in range(coarse.n_mics):
        gf = bempp.GridFunction(space, coefficients=coeffs[:, m])
        far[:, m] = 4 * np.pi * (ff.single_layer(space, dirs.T, k).evaluate(gf)[0]
                                 + (1j / k) * ff.double_layer(space, dirs.T, k).evaluate(gf)[0])
        pts = (r * dirs).T
        g0 = np.exp(1j * k * r) / (4 * np.pi * r)
        near[:, m] = (pot.single_layer(space, pts, k).evaluate(gf)[0]
                      + (1j / k) * pot.double_layer(space, pts, k).evaluate(gf)[0]) / g0
    mine_far = field_from_densities(coarse.vertices, coarse.faces, z, f_hz, coarse.c, dirs)
    mine_near = field_from_densities(coarse.vertices, coarse.faces, z, f_hz, coarse.c, dirs,
                                     np.full(12, r))
    assert np.allclose(mine_far, np.conj(far), rtol=1e-6, atol=1e-6 * np.abs(far).max())
    assert np.allclose(mine_near, np.conj(near), rtol=1e-6, atol=1e-6 * np.abs(near).max())


@pytest.mark.slow
def test_cache_resumes_without_solving(coarse, cache):
    coarse.transfer([300.0], fibonacci_grid(4))
    again = MeshHead(sphere_mesh(2), mics(), cache=cache, freq_grid_hz=None)
    assert again.solve([300.0]) == 0                         # found, not solved


@pytest.mark.slow
def test_done_when_default_head_icosphere_within_minus_35_db(cache):
    """The issue's criterion: a 1280-face icosphere of the default head's radius and
    microphones against RigidSphereHead, 200 directions. Measured -63.2, -56.6, -52.0,
    -45.3 dB at 250, 500, 1000, 2000 Hz."""
    import dataclasses

    from sim.head import default_head

    sphere = dataclasses.replace(default_head(), source_distance=None)
    head = MeshHead(sphere_mesh(3, sphere.radius), sphere.mic_positions_m, cache=cache)
    dirs = fibonacci_grid(200)
    f = [250.0, 500.0, 1000.0, 2000.0]
    errs = [error_db(h, r) for h, r in zip(head.transfer(f, dirs), sphere.transfer(f, dirs))]
    assert max(errs) < -35, errs


def _fake_densities(vertices, faces, mic_triangle, mic_bary, freq_hz, c):
    """A stand-in for the bempp solve (the executor's plumbing, not the physics)."""
    return np.full((len(vertices), len(mic_triangle)), freq_hz + 0j)


def test_executor_spreads_frequencies_through_the_cache(tmp_path, monkeypatch):
    from sim.evaluate.executor import Executor

    monkeypatch.setattr("sim.head.mesh.solve_densities", _fake_densities)
    # the stand-in uses no OpenCL, so forking is safe whatever this process solved before
    monkeypatch.setattr("sim.head.mesh.fork_safe", lambda: True)
    seen = []
    with Executor(workers=2) as ex:
        head = MeshHead(sphere_mesh(), mics(), cache=Cache(tmp_path), executor=ex,
                        progress=lambda done, total: seen.append((done, total)),
                        freq_grid_hz=None)
        assert head.solve([100.0, 200.0, 300.0, 0.0]) == 3
    assert seen[0] == (0, 3) and seen[-1] == (3, 3)
    plain = MeshHead(sphere_mesh(), mics(), cache=Cache(tmp_path), freq_grid_hz=None)
    assert plain.solve([100.0, 200.0, 300.0]) == 0          # the workers' entries
    for f_hz in (100.0, 300.0):
        assert np.all(plain.densities(f_hz)[1] == f_hz)


@pytest.mark.slow
def test_interpolated_between_solves_against_direct(coarse, cache):
    """The default grid (:data:`sim.head.mesh.DEFAULT_FREQ_GRID_HZ`) between its
    solves against direct solves there: the 320-triangle sphere, plane waves and a
    source at 1.1 m, 100 directions."""
    from sim.head.mesh import DEFAULT_FREQ_GRID_HZ

    interp = MeshHead(sphere_mesh(2), mics(), cache=cache)
    assert interp.freq_grid_hz == DEFAULT_FREQ_GRID_HZ
    dirs = fibonacci_grid(100)
    f = [62.5, 437.5, 1375.0]
    for r in (None, 1.1):
        e = [error_db(h, x) for h, x in zip(interp.transfer(f, dirs, r),
                                             coarse.transfer(f, dirs, r))]
        assert max(e) < -50, (r, e)
    on = interp.transfer([500.0], dirs)                       # a grid point: the solve
    assert np.allclose(on, coarse.transfer([500.0], dirs), rtol=1e-12, atol=0)


@pytest.mark.slow
def test_tabulated_mesh_head_reads_back_its_bins(cache):
    """The BEM head tabulated (sim.head.tabulated) on a 30 deg grid at fs 2 kHz: the
    table equals the head at its directions and bins."""
    from sim.geometry import sphere_grid
    from sim.head.tabulated import TabulatedHead

    head = MeshHead(sphere_mesh(1), mics(), source_distance=1.1, cache=cache)
    grid = sphere_grid(30)
    table = TabulatedHead(head, fs=2000, n_taps=32, directions=grid, cache=cache)
    f = np.fft.rfftfreq(32, 1 / 2000)[:-1]
    want = head.transfer(f, grid)
    assert np.max(np.abs(table.transfer(f, grid) - want)) < 1e-9 * np.max(np.abs(want))
    assert "BEM mesh head" in table.describe() and "tabulated" in table.describe()


#: The body of the test below, run in a fresh Python: the suite's own process has
#: solved with OpenCL by then, and a fork would inherit that context.
_WORKERS_SCRIPT = """
import sys, warnings, numpy as np
sys.path.insert(0, sys.argv[1])
from test_mesh_head import sphere_mesh, mics
from sim.cache import Cache
from sim.evaluate.executor import Executor
from sim.geometry import fibonacci_grid
from sim.head.bem_solve import backend
from sim.head.mesh import MeshHead, fork_safe
tmp, f, dirs = sys.argv[2], [150.0, 300.0, 450.0], fibonacci_grid(20)
assert fork_safe()
with Executor(workers=2) as ex:
    head = MeshHead(sphere_mesh(1), mics(), cache=Cache(tmp + '/a'), executor=ex,
                    freq_grid_hz=None)
    assert head.solve(f) == 3
serial = MeshHead(sphere_mesh(1), mics(), cache=Cache(tmp + '/b'), freq_grid_hz=None)
want = serial.transfer(f, dirs)
got = MeshHead(sphere_mesh(1), mics(), cache=Cache(tmp + '/a'),
               freq_grid_hz=None).transfer(f, dirs)
print('relative difference', np.max(np.abs(got - want)) / np.max(np.abs(want)))
assert np.max(np.abs(got - want)) < 1e-10 * np.max(np.abs(want))
if backend() == 'opencl':
    assert not fork_safe()
    with Executor(workers=2) as ex:
        again = MeshHead(sphere_mesh(1), mics(), cache=Cache(tmp + '/c'), executor=ex,
                         freq_grid_hz=None)
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter('always')
            assert again.solve(f[:2]) == 2
        assert any('solved here' in str(x.message) for x in w)
print('ok', backend())
"""


@pytest.mark.slow
def test_workers_solve_for_real_and_agree_with_one_process(tmp_path):
    """Two forked workers solve a 42-vertex sphere at three frequencies (bempp for real,
    OpenCL where installed) into the cache; the transfer read from their solutions
    equals the one solved in the parent. Once the parent has made its OpenCL context,
    which forked workers cannot use (measured: they hang), the head solves in the
    parent instead, with a warning."""
    import subprocess
    import sys
    from pathlib import Path

    tests = Path(__file__).resolve().parent
    env = {**os.environ, "PYTHONPATH": str(tests.parent)}
    run = subprocess.run([sys.executable, "-c", _WORKERS_SCRIPT, str(tests), str(tmp_path)],
                         capture_output=True, text=True, timeout=900, env=env)
    assert run.returncode == 0 and "ok" in run.stdout, run.stdout + run.stderr[-2000:]
