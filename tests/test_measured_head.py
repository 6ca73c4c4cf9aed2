"""Heads from measured positions: the sphere fit, the EARS array, the off-surface series,
the scenario's head options and the interface every head shares."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.special import eval_legendre, spherical_jn, spherical_yn

from sim.geometry import FRONT, Directions, fibonacci_grid, sphere_grid
from sim.head import FreeFieldArray, RigidSphereHead, SofaHead, default_head, write_sofa
from sim.head.base import frontmost_mic
from sim.head.factory import EARS_POSITIONS, head_from_spec, layout_head, make_head
from sim.head.freefield import free_field_transfer
from sim.head.measured import (
    fit_sphere,
    fit_sphere_algebraic,
    measured_head,
    read_positions,
    sphere_head_from_positions,
)
from sim.head.sphere import nao_like_head
from sim.head.sphere_radial import radial_factors, static_radial_factors
from sim.scenario import ScenarioError, load_scenario
from sim.scene import build_head

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "scenarios" / "two_speaker.yaml"
NAO_SCENARIO = ROOT / "scenarios" / "two_speaker_nao_like.yaml"
needs_ears = pytest.mark.skipif(
    not EARS_POSITIONS.is_file(),
    reason=f"needs {EARS_POSITIONS} (../shared/data beside the repository), not present")


def _write_csv(path: Path, pos, mic=True) -> Path:
    lines = ["mic,x_m,y_m,z_m" if mic else "x_m,y_m,z_m"]
    for i, (x, y, z) in enumerate(pos):
        lines.append((f"{i + 1}," if mic else "") + ",".join(repr(float(v)) for v in (x, y, z)))
    path.write_text("\n".join(lines) + "\n")
    return path


def _synthetic(n=20, centre=(0.012, -0.021, 0.004), radius=0.061, noise=0.0, seed=7):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return np.asarray(centre) + radius * u + noise * rng.standard_normal((n, 3))


# -------------------------------------------------------------------------------- fit
def test_fit_recovers_an_exact_sphere():
    p = _synthetic()
    for fit in (fit_sphere_algebraic(p), fit_sphere(p)):
        np.testing.assert_allclose(fit.centre_m, [0.012, -0.021, 0.004], atol=1e-12)
        assert fit.radius_m == pytest.approx(0.061, abs=1e-12)
        assert fit.max_abs_m < 1e-12


def test_fit_recovers_a_sphere_from_noisy_positions():
    # 0.5 mm noise per coordinate on 20 points: only its radial part moves the fit, and
    # the standard error of a centre coordinate is about 0.5 mm * sqrt(3 / 20) = 0.19 mm.
    # Measured over seeds 0..9: centre error <= 0.62 mm (worst coordinate), radius error
    # <= 0.36 mm, residual rms 0.34 .. 0.55 mm (the noise's radial part, 0.5 mm).
    for seed in range(10):
        fit = fit_sphere(_synthetic(noise=5e-4, seed=seed))
        assert np.abs(fit.centre_m - [0.012, -0.021, 0.004]).max() < 7e-4
        assert abs(fit.radius_m - 0.061) < 4e-4
        assert 3e-4 < fit.rms_m < 6e-4


def test_geometric_fit_is_the_least_squares_optimum():
    """The geometric fit minimises sum(|p - c| - r)^2: the residuals sum to zero (d/dr),
    and neither the algebraic fit nor a nudged sphere has a smaller sum of squares."""
    p = _synthetic(n=12, noise=2e-3, seed=3)
    fit = fit_sphere(p)
    assert abs(fit.residuals_m.sum()) < 1e-12
    alg = fit_sphere_algebraic(p)
    best = np.sum(fit.residuals_m ** 2)
    assert best <= np.sum(alg.residuals_m ** 2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        dc, dr = 1e-4 * rng.standard_normal(3), 1e-4 * rng.standard_normal()
        res = np.linalg.norm(p - fit.centre_m - dc, axis=1) - fit.radius_m - dr
        assert np.sum(res ** 2) > best


def test_fit_is_polished_to_the_minimum_itself():
    """least_squares stops anywhere within ~1e-12 of the flat minimum, where rounding
    (the BLAS kernel) decides; the Gauss-Newton polish returns the minimum to rounding
    from any start that close, so another CPU gets the same head."""
    from sim.head.measured import _polish

    p = _synthetic(n=12, noise=2e-3, seed=3)
    fit = fit_sphere(p)
    v = np.r_[fit.centre_m, fit.radius_m]
    rng = np.random.default_rng(4)
    for _ in range(5):
        w = _polish(p, v + 1e-9 * rng.standard_normal(4))
        np.testing.assert_allclose(w, v, rtol=0, atol=2e-17)


def test_fit_refuses_coplanar_points():
    ang = np.linspace(0, 2 * np.pi, 6, endpoint=False)
    p = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(6)]) * 0.05
    with pytest.raises(ValueError, match="one plane"):
        fit_sphere(p)


# ---------------------------------------------------------------------- positions file
@pytest.mark.parametrize("text, match", [
    ("a,b,c\n1,2,3\n", r"columns x_m, y_m, z_m missing"),
    ("x_m,y_m\n0.1,0.2\n", r"column z_m missing"),
    ("x_m,y_m,z_m\n0.1,0,0\n0,abc,0\n0,0,0.1\n0.1,0.1,0\n", r"column y_m, row 2: 'abc'"),
    ("x_m,y_m,z_m\n0.1,0,0\n0,3,0\n0,0,0.1\n0.1,0.1,0\n", r"column y_m, row 2.*within"),
    ("x_m,y_m,z_m\n0.1,0,0\n0,0.1,0\n", r"2 microphones; a sphere fit needs at least 4"),
    ("", r"not a readable CSV"),
])
def test_read_positions_errors_name_the_file_and_column(tmp_path, text, match):
    p = tmp_path / "pos.csv"
    p.write_text(text)
    with pytest.raises(ValueError, match=match) as e:
        read_positions(p)
    assert str(e.value).startswith(str(p)) and "\n" not in str(e.value)


def test_read_positions_keeps_order_and_labels(tmp_path):
    pos = _synthetic(n=6)
    pf = read_positions(_write_csv(tmp_path / "p.csv", pos))
    np.testing.assert_array_equal(pf.positions_m, pos)
    assert pf.labels == ("1", "2", "3", "4", "5", "6")
    pf = read_positions(_write_csv(tmp_path / "q.csv", pos, mic=False))
    assert pf.labels == ("1", "2", "3", "4", "5", "6")


def test_head_from_synthetic_positions(tmp_path):
    pos = _synthetic(n=8, noise=1e-3, seed=1)
    fit = fit_sphere(pos)
    head = measured_head(_write_csv(tmp_path / "p.csv", pos))
    assert head.radius == pytest.approx(fit.radius_m, rel=1e-12)
    rel = pos - fit.centre_m
    # projected: same directions from the fitted centre, moved by each residual
    np.testing.assert_allclose(head.mic_directions.vectors,
                               rel / np.linalg.norm(rel, axis=1, keepdims=True), atol=1e-12)
    dev = np.linalg.norm(head.mic_positions_m - rel, axis=1)
    np.testing.assert_allclose(dev, np.abs(fit.residuals_m), atol=1e-12)
    exact = measured_head(tmp_path / "p.csv", placement="exact")
    np.testing.assert_allclose(exact.mic_positions_m, rel, atol=1e-15)
    assert exact.radius == pytest.approx(np.linalg.norm(rel, axis=1).min(), rel=1e-12)
    with pytest.raises(ValueError, match="placement"):
        sphere_head_from_positions(pos, placement="snap")


# ------------------------------------------------------------------------- EARS array
@needs_ears
def test_ears_head_matches_the_file():
    pf = read_positions(EARS_POSITIONS)
    fit = fit_sphere(pf.positions_m)
    head = layout_head("ears")
    assert head.n_mics == 12 and pf.labels == tuple(str(i) for i in range(1, 13))
    rel = pf.positions_m - fit.centre_m
    dev = np.linalg.norm(head.mic_positions_m - rel, axis=1)
    assert dev.max() < 5e-3                      # within 5 mm of the file; measured 3.95 mm
    assert fit.max_abs_m < 4e-3                  # the data README: within 4 mm
    assert 0.055 < head.radius < 0.062           # README: about 58.3 mm
    assert np.sum(head.mic_positions_m[:, 0] < 0) == 7
    assert frontmost_mic(head) == 1              # LOCATA's microphone 2, the study's ref
    assert head.source_distance == 1.1
    exact = layout_head("ears", placement="exact")
    np.testing.assert_allclose(exact.mic_positions_m, rel, atol=1e-15)
    assert frontmost_mic(exact) == 1


@needs_ears
def test_shipped_scenario_builds_the_ears_head():
    """two_speaker.yaml (the study) is on the EARS head; two_speaker_nao_like.yaml on the
    old invented one."""
    head = build_head(load_scenario(SHIPPED))
    np.testing.assert_array_equal(head.mic_positions_m, layout_head("ears").mic_positions_m)
    assert "ears" in head.describe()
    old = build_head(load_scenario(NAO_SCENARIO))
    np.testing.assert_array_equal(old.mic_positions_m, nao_like_head().mic_positions_m)


# --------------------------------------------------------------- off-surface series
def _h2(n, x, derivative=False):
    return spherical_jn(n, x, derivative) - 1j * spherical_yn(n, x, derivative)


@pytest.mark.parametrize("r_s", [None, 1.1, 0.2])
def test_exact_radius_matches_the_textbook_series(r_s):
    """sum (2n+1) R_n [j_n(kr) - j_n'(ka)/h_n'(ka) h_n(kr)] P_n, straight from scipy."""
    a, c = 0.06, 343.0
    mics = Directions.from_degrees([90, 120, 200, 300], [90, 60, 100, 150])
    radii = np.array([0.06, 0.062, 0.065, 0.07])
    head = RigidSphereHead(a, mics, c=c, mic_radii=radii)
    f = np.array([100.0, 1000.0, 4000.0, 8000.0])
    H = head.transfer(f, FRONT, distance=r_s)[:, 0]
    mu = mics.vectors @ FRONT.vectors[0]
    for i, fi in enumerate(f):
        k = 2 * np.pi * fi / c
        ref = np.zeros(4, complex)
        for n in range(80):
            b = spherical_jn(n, k * radii) - (spherical_jn(n, k * a, True)
                                              / _h2(n, k * a, True) * _h2(n, k * radii))
            rad = 1j ** n if r_s is None else -1j * k * r_s * np.exp(1j * k * r_s) * _h2(n, k * r_s)
            ref += (2 * n + 1) * rad * b * eval_legendre(n, mu)
        np.testing.assert_allclose(H[i], ref, rtol=0, atol=1e-10)   # measured 3e-12


def test_exact_radius_limits():
    mics = Directions.from_degrees([90, 180, 300], [90, 45, 120])
    grid = sphere_grid(10.0)
    f = np.array([0.0, 500.0, 3000.0, 8000.0])
    # on the surface: the surface series
    on = RigidSphereHead(0.07, mics, 1.1, mic_radii=np.full(3, 0.07))
    np.testing.assert_allclose(on.transfer(f, grid), RigidSphereHead(0.07, mics, 1.1)
                               .transfer(f, grid), rtol=0, atol=1e-13)
    # a vanishing sphere: free field at the microphones' positions (error O((ka)^2))
    radii = np.array([0.05, 0.06, 0.08])
    tiny = RigidSphereHead(1e-4, mics, mic_radii=radii)
    for d in (None, 1.1):
        np.testing.assert_allclose(
            tiny.transfer(f[1:], grid, distance=d),
            free_field_transfer(f[1:], grid, tiny.mic_positions_m, d), rtol=0, atol=1e-6)
    # static limit is continuous with the low-frequency response
    head = RigidSphereHead(0.045, mics, 0.3, mic_radii=radii)
    np.testing.assert_allclose(head.transfer([0.0], grid), head.transfer([1e-5], grid),
                               rtol=0, atol=1e-7)       # O(k) phase: about 1e-8 here


def test_radial_factors():
    x = np.array([1e-12, 0.3, 2.0, 9.0])
    g = radial_factors(x, 60, np.array([1.0, 1.05, 1.3]))
    np.testing.assert_allclose(g[:, :, 0], 1.0, atol=1e-9)        # Wronskian at r = a
    np.testing.assert_allclose(g[0], static_radial_factors(np.arange(60)[:, None],
                                                           np.array([1.0, 1.05, 1.3])))
    # direct ratio b_n(kr) / b_n(ka) where scipy has no overflow
    n, xx, t = 5, 2.0, 1.3
    b = lambda z: spherical_jn(n, z) - spherical_jn(n, xx, True) / _h2(n, xx, True) * _h2(n, z)
    assert g[2, n, 2] == pytest.approx((b(t * xx) / b(xx)).real, rel=1e-12)
    with pytest.raises(ValueError, match="r >= a"):
        radial_factors(x, 4, np.array([0.9]))


def test_mic_radii_checks():
    mics = Directions.from_degrees([90, 270], [90, 90])
    with pytest.raises(ValueError, match="inside the sphere"):
        RigidSphereHead(0.06, mics, mic_radii=[0.05, 0.07])
    with pytest.raises(ValueError, match="one radius per microphone"):
        RigidSphereHead(0.06, mics, mic_radii=[0.07])
    with pytest.raises(ValueError, match="greater than 0.08"):
        RigidSphereHead(0.06, mics, 0.075, mic_radii=[0.06, 0.08])


# ------------------------------------------------------------- the shared interface
def _every_head(tmp_path):
    sofa = tmp_path / "h.sofa"
    write_sofa(RigidSphereHead(mic_directions=Directions.from_degrees([0, 180], [90, 90])),
               sofa, sphere_grid(30.0), 16000)
    heads = [nao_like_head(), FreeFieldArray(nao_like_head().mic_positions_m),
             SofaHead(sofa), measured_head(_write_csv(tmp_path / "p.csv", _synthetic(n=6))),
             measured_head(tmp_path / "p.csv", placement="exact"),
             make_head("freefield", positions_file=tmp_path / "p.csv")]
    if EARS_POSITIONS.is_file():
        heads += [default_head(), layout_head("ears")]
    return heads


def test_every_head_has_positions_and_describe(tmp_path):
    for head in _every_head(tmp_path):
        pos = head.mic_positions_m
        assert pos.shape == (head.n_mics, 3) and np.all(np.isfinite(pos))
        line = head.describe()
        assert isinstance(line, str) and line and "\n" not in line
        assert str(head.n_mics) in line


def test_nao_like_is_the_old_default():
    """The old default stays available under its name, unchanged (its first microphone
    straight ahead at theta 85 deg on 87.5 mm, as in sim.head.sphere.DEFAULT_MIC_DEG)."""
    old, new = nao_like_head(), layout_head("nao_like")
    np.testing.assert_array_equal(new.mic_positions_m, old.mic_positions_m)
    np.testing.assert_allclose(old.mic_positions_m[0], 0.0875 * np.array(
        [0.0, np.sin(np.radians(85)), np.cos(np.radians(85))]), atol=1e-15)
    assert old.radius == 0.0875 and old.source_distance == 1.1 and frontmost_mic(old) == 0


@needs_ears
def test_head_from_spec(tmp_path):
    p = _write_csv(tmp_path / "p.csv", _synthetic(n=6))
    assert head_from_spec("default").describe() == default_head().describe()
    assert head_from_spec(f"positions:{p}").mic_radii is None
    assert head_from_spec(f"positions:{p}:exact").mic_radii is not None
    assert isinstance(head_from_spec("freefield:nao_like"), FreeFieldArray)
    for bad in ("bad", "layout:", "layout:nope", f"positions:{tmp_path / 'none.csv'}"):
        with pytest.raises(ValueError):
            head_from_spec(bad)


# ------------------------------------------------------------------- scenario option
def _scenario(tmp_path, **head) -> Path:
    d = yaml.safe_load(SHIPPED.read_text())
    d["head"].pop("layout")
    d["head"].update(head)
    p = tmp_path / "sc" / "s.yaml"
    p.parent.mkdir(exist_ok=True)
    p.write_text(yaml.safe_dump(d))
    return p


def test_scenario_positions_file_relative_to_the_scenario(tmp_path):
    pos = _synthetic(n=9, noise=1e-3)
    (tmp_path / "sc" / "arrays").mkdir(parents=True)
    _write_csv(tmp_path / "sc" / "arrays" / "mine.csv", pos)
    sc = load_scenario(_scenario(tmp_path, positions_file="arrays/mine.csv", n_mics=9))
    head = build_head(sc)
    ref = measured_head(tmp_path / "sc" / "arrays" / "mine.csv")
    np.testing.assert_array_equal(head.mic_positions_m, ref.mic_positions_m)
    sc = load_scenario(_scenario(tmp_path, positions_file="arrays/mine.csv",
                                 placement="exact", radius_m=0.05))
    assert build_head(sc).radius == 0.05 and build_head(sc).mic_radii is not None
    sc = load_scenario(_scenario(tmp_path, model="freefield",
                                 positions_file="arrays/mine.csv"))
    assert isinstance(build_head(sc), FreeFieldArray)
    sc = load_scenario(_scenario(tmp_path, layout="nao_like", radius_m=0.0875))
    np.testing.assert_array_equal(build_head(sc).mic_positions_m,
                                  nao_like_head().mic_positions_m)


@pytest.mark.parametrize("setup, head, match", [
    (None, {"positions_file": "none.csv"}, r"head\.positions_file: positions file not "
                                           r"found: .*none\.csv"),
    ("\x00\xff garbage\n\"open", {"positions_file": "p.csv"},
     r"head\.positions_file: .*p\.csv: not a readable CSV"),
    ("x_m,y_m\n1,2\n", {"positions_file": "p.csv"},
     r"head\.positions_file: .*p\.csv: column z_m missing"),
    ("x_m,y_m,z_m\n0.1,0,0\n0,0.1,0\n-0.1,0,0\n0,-0.1,0\n", {"positions_file": "p.csv"},
     r"head\.positions_file: .*p\.csv: the positions lie on one plane"),
    (None, {"layout": "nope"}, r"head\.layout: .*unknown layout 'nope'"),
    ("ok", {"positions_file": "p.csv", "mic_directions_deg": [[90, 90]]},
     r"head\.mic_directions_deg: remove it"),
    ("ok", {"positions_file": "p.csv", "n_mics": 3}, r"head\.n_mics: is 3 but"),
    ("ok", {"positions_file": "p.csv", "layout": "nao_like"}, r"head\.layout: remove it"),
    (None, {"layout": "nao_like", "mic_directions_deg": [[90, 90]]},
     r"head\.mic_directions_deg: remove it"),
    ("ok", {"positions_file": "p.csv", "placement": "snap"}, r"head\.placement"),
])
def test_scenario_head_errors_are_one_line(tmp_path, setup, head, match):
    (tmp_path / "sc").mkdir()
    if setup == "ok":
        _write_csv(tmp_path / "sc" / "p.csv", _synthetic(n=6))
    elif setup is not None:
        (tmp_path / "sc" / "p.csv").write_bytes(setup.encode("latin-1"))
    with pytest.raises(ScenarioError, match=match) as e:
        load_scenario(_scenario(tmp_path, **head))
    assert "\n" not in str(e.value)


def test_fibonacci_positions_give_a_working_head(tmp_path):
    """Any positions file: 16 microphones on a 7 cm sphere, a design-ready head."""
    g = fibonacci_grid(16)
    head = measured_head(_write_csv(tmp_path / "f.csv", 0.07 * g.vectors + [0.01, 0, 0]))
    assert head.radius == pytest.approx(0.07, rel=1e-9)
    np.testing.assert_allclose(head.mic_positions_m, 0.07 * g.vectors, atol=1e-9)
    H = head.transfer([0.0, 1000.0], FRONT)
    assert H.shape == (2, 1, 16) and np.allclose(H[0], 1.0 + 0.0j, atol=0.2)


@needs_ears
def test_the_default_head_is_the_study_array():
    """DEFAULT_LAYOUT = "ears": the default head is the EARS sphere, reference mic index 1
    (LOCATA's mic 2)."""
    head = default_head()
    np.testing.assert_array_equal(head.mic_positions_m, layout_head("ears").mic_positions_m)
    assert frontmost_mic(head) == 1 and head.source_distance == 1.1


def test_scenario_dump_and_reload_builds_the_same_head(tmp_path):
    """The batch dumps a scenario and parses it again: the fitted radius survives."""
    from sim.scenario import parse_scenario

    (tmp_path / "sc").mkdir()
    p = _write_csv(tmp_path / "sc" / "p.csv", _synthetic(n=7, noise=1e-3))
    for placement in ("project", "exact"):
        sc = load_scenario(_scenario(tmp_path, positions_file=str(p), placement=placement))
        head = build_head(sc)
        assert sc.head.radius_m == head.radius != 0.0875
        again = build_head(parse_scenario(sc.model_dump(mode="json")))
        assert again.radius == head.radius
        np.testing.assert_array_equal(again.mic_positions_m, head.mic_positions_m)


def test_default_head_without_the_positions_file_is_one_line(monkeypatch, tmp_path):
    """Where ../shared/data is absent the default head fails with one line naming the file
    (and the way out), not a traceback from pandas."""
    import sim.head.factory as factory

    missing = tmp_path / "arrays" / "locata_benchmark2.csv"
    monkeypatch.setitem(factory.HEAD_LAYOUTS, "ears", missing)
    with pytest.raises(ValueError) as err:
        default_head()
    msg = str(err.value)
    assert "\n" not in msg and str(missing) in msg and "not found" in msg
    assert "nao_like" in msg
