"""RLSFI design: the fast solver against cvxpy, closed forms and the constraints."""

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from beamforming.desired import desired_response
from beamforming.rlsfi import design_rlsfi, gram, solve_rlsfi
from sim.geometry import Directions, ring_grid, sphere_grid
from sim.head import FreeFieldArray
from sim.head.factory import default_head

LOOK = Directions.from_degrees(90.0, 90.0)
# both WNG-active (low) and inactive (high) frequencies for both designs
FREQS = np.array([200.0, 400.0, 1000.0, 1750.0, 3000.0, 5000.0])


@pytest.fixture(scope="module")
def head():
    return default_head()


@pytest.fixture(scope="module", params=["2d", "1d"])
def problem(request, head):
    grid = sphere_grid(5.0) if request.param == "2d" else ring_grid(90.0)
    G = head.transfer(FREQS, grid)
    b = desired_response(grid, LOOK)
    return request.param, grid, G, b


@pytest.fixture(scope="module")
def designs(head, problem):
    name, grid, G, b = problem
    fast = design_rlsfi(head, FREQS, grid, b, LOOK, -20, solver="fast", G=G)
    ref = design_rlsfi(head, FREQS, grid, b, LOOK, -20, solver="cvxpy", G=G)
    return name, fast, ref


def _ls_equality(G, b, d):
    """Independent equality-constrained LS: w = w0 + Z y, y = lstsq(G Z, b - G w0)."""
    a = np.conj(d)
    w0 = a / np.vdot(a, a).real
    Z = scipy.linalg.null_space(a[None, :].conj())      # a^H Z = 0
    y = scipy.linalg.lstsq(G @ Z, b - G @ w0)[0]
    return w0 + Z @ y


def test_fast_matches_cvxpy_on_sphere_head(designs):
    name, fast, ref = designs
    # the subset covers active and inactive WNG constraints
    assert fast.wng_active.any() and (~fast.wng_active).any(), name
    rel = np.abs(fast.objective - ref.objective) / ref.objective
    assert rel.max() < 1e-6, (name, rel)
    # the weights only as far as Clarabel pins them where the objective is flat: measured
    # 1.1e-4 at 200 Hz in 2-D (the EARS sphere; 1.6e-5 at 400 Hz, below 1e-10 above)
    werr = np.abs(fast.weights - ref.weights).max(axis=1) / np.abs(ref.weights).max(axis=1)
    assert werr.max() < 2e-4, (name, werr)
    # the fast solution is never worse than the interior-point one
    assert np.all(fast.objective <= ref.objective * (1 + 1e-9))


def test_constraints_hold(head, designs):
    _, fast, ref = designs
    d = head.transfer(FREQS, LOOK)[:, 0, :]
    for des in (fast, ref):
        assert np.abs(np.sum(d * des.weights, axis=1) - 1).max() < 1e-8
        assert np.all(des.wng_db >= -20 - 1e-9)
    # active: exactly on the bound (secular equation solved to machine precision)
    on = fast.wng_active
    np.testing.assert_allclose(np.sum(np.abs(fast.weights[on]) ** 2, axis=1), 100.0, rtol=1e-12)
    assert np.all(fast.mu[on] > 0) and np.all(fast.mu[~on] == 0)


def test_inactive_equals_equality_constrained_ls(problem, designs):
    _, grid, G, b = problem
    _, fast, _ = designs
    d = default_head().transfer(FREQS, LOOK)[:, 0, :]
    for k in np.flatnonzero(~fast.wng_active):
        w_ls = _ls_equality(G[k], b, d[k])
        np.testing.assert_allclose(fast.weights[k], w_ls, rtol=0, atol=1e-7 * np.abs(w_ls).max())


def test_gamma_equal_n_collapses_to_delay_and_sum():
    rng = np.random.default_rng(3)
    pos = rng.uniform(-0.08, 0.08, (7, 3))
    head = FreeFieldArray(pos)
    grid = sphere_grid(15.0)
    f = np.array([250.0, 1000.0, 4000.0])
    look = Directions.from_degrees(30.0, 70.0)
    des = design_rlsfi(head, f, grid, desired_response(grid, look), look,
                       wng_db=10 * np.log10(7))
    d = head.transfer(f, look)[:, 0, :]
    np.testing.assert_allclose(des.weights, np.conj(d) / 7, atol=1e-12)
    np.testing.assert_allclose(des.wng_db, 10 * np.log10(7), atol=1e-9)


def test_rank_deficient_min_norm():
    """M < N: zero residual, the minimum-norm distortionless interpolant."""
    rng = np.random.default_rng(5)
    F, M, N = 3, 4, 9
    G = rng.standard_normal((F, M, N)) + 1j * rng.standard_normal((F, M, N))
    b = rng.random(M)
    d = rng.standard_normal((F, N)) + 1j * rng.standard_normal((F, N))
    w, info = solve_rlsfi(G, b, d, wng_db=-40)
    assert not info["wng_active"].any()
    for k in range(F):
        np.testing.assert_allclose(w[k], _ls_equality(G[k], b, d[k]), atol=1e-9)
        assert info["objective"][k] < 1e-12 * np.sum(b ** 2)


@settings(max_examples=6)              # derandomised: the headroom profile (conftest.py)
@given(seed=st.integers(0, 2**31 - 1), M=st.integers(3, 60), N=st.integers(2, 8),
       frac=st.floats(0.0, 1.0))
def test_random_G_fast_matches_cvxpy(seed, M, N, frac):
    rng = np.random.default_rng(seed)
    F = 2
    G = rng.standard_normal((F, M, N)) + 1j * rng.standard_normal((F, M, N))
    b = rng.random(M)
    d = rng.standard_normal((F, N)) + 1j * rng.standard_normal((F, N))
    # a bound anywhere between far below and just below the limit ||d||^2
    lim = 10 * np.log10(np.sum(np.abs(d) ** 2, axis=1).min())
    wng = lim - 0.01 - 30 * frac
    wf, fi = solve_rlsfi(G, b, d, wng, "fast")
    wc, ci = solve_rlsfi(G, b, d, wng, "cvxpy")
    scale = max(np.sum(b ** 2), 1.0)
    assert np.all(np.abs(fi["objective"] - ci["objective"]) <= 1e-6 * np.maximum(ci["objective"], 1e-3 * scale))
    # Clarabel's point is judged, not trusted: it may lie just outside the WNG ball
    # (measured up to 1.1e-10 relative, seed 197891, M 3, N 2, frac 0), which lowers its
    # objective by mu * violation to first order (mu: the bound's multiplier; there
    # 1.832e-9 predicted, 1.837e-9 seen), so ours may exceed its value by that much.
    gamma = 10 ** (wng / 10)
    excess = np.maximum(np.sum(np.abs(wc) ** 2, axis=1) - 1 / gamma, 0.0)
    assert np.all(gamma * excess <= 1e-8)
    slack = np.where(excess > 0, fi["mu"] * excess, 0.0)
    assert np.all(fi["objective"] <= ci["objective"] + 1.01 * slack + 1e-9 * scale)
    assert np.abs(np.sum(d * wf, axis=1) - 1).max() < 1e-8
    assert np.all(fi["wng_db"] >= wng - 1e-9)
    if M >= N:      # unique solution
        np.testing.assert_allclose(wf, wc, atol=1e-4 * np.abs(wc).max())


def test_gram_matches_complex_product():
    rng = np.random.default_rng(0)
    G = rng.standard_normal((4, 30, 5)) + 1j * rng.standard_normal((4, 30, 5))
    np.testing.assert_allclose(gram(G), G.conj().transpose(0, 2, 1) @ G, atol=1e-12)


# ---- errors ------------------------------------------------------------------------
def test_wng_above_maximum_raises():
    head = FreeFieldArray(np.random.default_rng(1).uniform(-0.05, 0.05, (4, 3)))
    grid = sphere_grid(30.0)
    with pytest.raises(ValueError, match=r"6\.0206 dB at 500 Hz"):
        design_rlsfi(head, [500.0], grid, desired_response(grid, LOOK), LOOK, wng_db=6.1)


def test_infeasible_max_wng_falls_back_to_delay_and_sum(head):
    """Where the bound exceeds ||d||^2 the feasible set is empty; its limit as the bound
    falls to ||d||^2 is the single point conj(d)/||d||^2 (Cauchy-Schwarz), which
    infeasible='max_wng' returns there, while the feasible frequencies are solved as
    usual (the same weights as a design on those frequencies alone)."""
    grid = sphere_grid(15.0)
    f = np.array([300.0, 1000.0, 3000.0])
    b = desired_response(grid, LOOK)
    d = head.transfer(f, LOOK)[:, 0, :]
    dd_db = 10 * np.log10(np.sum(np.abs(d) ** 2, axis=1))
    bound = float(np.mean(np.sort(dd_db)[:2]))    # above the 1st limit, below the 2nd
    over = dd_db < bound
    assert over.any() and not over.all()
    with pytest.raises(ValueError, match="max_wng"):
        design_rlsfi(head, f, grid, b, LOOK, wng_db=bound)
    des = design_rlsfi(head, f, grid, b, LOOK, wng_db=bound, infeasible="max_wng")
    np.testing.assert_allclose(des.weights[over], np.conj(d[over]) /
                               np.sum(np.abs(d[over]) ** 2, axis=1)[:, None], atol=1e-12)
    np.testing.assert_array_equal(des.wng_feasible, ~over)
    alone = design_rlsfi(head, f[~over], grid, b, LOOK, wng_db=bound)
    np.testing.assert_allclose(des.weights[~over], alone.weights, atol=1e-12)
    assert np.all(des.wng_db[~over] >= bound - 1e-9)
    np.testing.assert_allclose(np.sum(d * des.weights, axis=1), 1.0, atol=1e-12)


def test_bad_inputs_raise(head):
    grid = sphere_grid(30.0)
    b = desired_response(grid, LOOK)
    with pytest.raises(ValueError, match="unknown solver"):
        design_rlsfi(head, [500.0], grid, b, LOOK, solver="mosek")
    with pytest.raises(ValueError, match="shape"):
        design_rlsfi(head, [500.0], grid, b[:-1], LOOK)
    with pytest.raises(ValueError, match="shape"):
        design_rlsfi(head, [500.0, 600.0], grid, b, LOOK, G=np.ones((1, grid.n, 12)))
    with pytest.raises(ValueError, match="length 1"):
        design_rlsfi(head, [500.0], grid, b, Directions.from_degrees([0, 1], [90, 90]))
    G = np.ones((1, 5, 3), complex)
    with pytest.raises(ValueError, match="zero"):
        solve_rlsfi(G, np.ones(5), np.zeros((1, 3)), -20)
    with pytest.raises(ValueError, match="real"):
        solve_rlsfi(G, np.ones(5) * 1j, np.ones((1, 3)), -20)
