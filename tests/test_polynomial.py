"""Polynomial RLSFI (RLSFIP): limits, exact cases, the cvxpy reference, steering, FIR."""

import numpy as np
import pytest

from beamforming import design_weights, method_params
from beamforming.desired import desired_response
from beamforming.fir import fir_filters, fir_freqs
from beamforming.polynomial import (
    SteeringRange,
    _cheb_basis,
    _exponents,
    branch_outputs,
    design_rlsfip,
    steer_output,
)
from beamforming.polynomial_ipm import prototype_rhs, quad_objective
from beamforming.polynomial_methods import steered_design
from beamforming.polynomial_solver import solve_rlsfip
from beamforming.registry import default_transfer
from beamforming.rlsfi import design_rlsfi, gram
from sim.geometry import Directions, ring_grid, sphere_grid
from sim.head.sphere import nao_like_head


@pytest.fixture(scope="module")
def head():
    """The old default head (nao_like), on which the solver checks and targets below were
    measured. On the EARS head the WNG bound binds at 0 Hz (multiplier 8.5e-5) and the
    2-D design's error between prototypes is 0.32 against the target 0.3."""
    return nao_like_head()


RING = ring_grid(90.0, 5.0)
FREQS = np.array([300.0, 1000.0, 3000.0, 6000.0])


def ring_prototypes(step_deg, lo=0.0, hi=180.0):
    az = np.arange(lo, hi + 1e-9, step_deg)
    return Directions.from_degrees(az, np.full(az.size, 90.0))


def test_order_zero_one_prototype_is_the_fixed_rlsfi_design(head):
    f = fir_freqs(64, 16000)
    look = Directions.from_degrees(60, 90)
    pd = design_rlsfip(head, f, RING, look, 0, wng_db=-10.0,
                       steering=SteeringRange((50.0, 70.0), (90.0, 90.0)))
    fx = design_rlsfi(head, f, RING, desired_response(RING, look), look, -10.0)
    w = pd.weights(look)
    # measured 4e-10 relative (the interior point stops at a 1e-11 relative gap)
    np.testing.assert_allclose(w, fx.weights, rtol=0, atol=1e-8 * np.abs(fx.weights).max())
    np.testing.assert_allclose(pd.objective, fx.objective, rtol=1e-9, atol=1e-12)


def test_polynomial_prototype_designs_are_reproduced_exactly():
    # Synthetic problem whose prototype designs are a polynomial in D: b_i = G w_i with
    # w_i = X^T v(D_i) and d_i chosen so that d_i^T w_i = 1, WNG bound inactive. The
    # objective reaches 0 at X, so the design must return X itself.
    rng = np.random.default_rng(3)
    M, N, F, I, P = 40, 6, 3, 9, 4
    D_proto = np.linspace(-1, 1, I)
    V = _cheb_basis(np.stack([D_proto, 0 * D_proto], 1), _exponents(P))
    X_true = rng.standard_normal((F, P + 1, N))
    G = rng.standard_normal((F, M, N)) + 0j
    W_true = np.einsum("ik,fkn->fin", V, X_true)
    B = np.einsum("mn,in->mi", G[0].real, W_true[0])          # real b_i (same G per f)
    G[:] = G[0]
    X_true[:] = X_true[0]
    W_true[:] = W_true[0]
    D = np.conj(W_true) / np.sum(np.abs(W_true) ** 2, axis=2, keepdims=True)
    X, info = solve_rlsfip(G, B, D, V, wng_db=-60.0)
    np.testing.assert_allclose(X, X_true, atol=1e-8)            # measured 2e-12
    assert info["objective"].max() < 1e-12 * np.sum(B ** 2)


@pytest.mark.parametrize("wng_db", [-20.0, -5.0])
def test_fast_solver_agrees_with_cvxpy_1d(head, wng_db):
    looks = ring_prototypes(15.0)
    fast = design_rlsfip(head, FREQS, RING, looks, 6, wng_db)
    ref = design_rlsfip(head, FREQS, RING, looks, 6, wng_db, solver="cvxpy")
    # measured: <= 2e-11 relative above 250 Hz
    np.testing.assert_allclose(fast.objective, ref.objective, rtol=1e-8)
    assert np.all(fast.objective <= ref.objective * (1 + 1e-8))


def test_fast_solver_agrees_with_cvxpy_2d(head):
    grid = sphere_grid(15.0)
    aa, tt = np.meshgrid(np.arange(30.0, 151, 30), [70.0, 90, 110], indexing="ij")
    looks = Directions.from_degrees(aa.ravel(), tt.ravel())
    f = np.array([500.0, 2000.0])
    fast = design_rlsfip(head, f, grid, looks, (3, 1), -15.0)
    ref = design_rlsfip(head, f, grid, looks, (3, 1), -15.0, solver="cvxpy")
    np.testing.assert_allclose(fast.objective, ref.objective, rtol=1e-8)


def test_wng_bound_holds_at_every_prototype(head):
    looks = ring_prototypes(15.0)
    for wng_db in (-20.0, -5.0, 0.0):
        pd = design_rlsfip(head, FREQS, RING, looks, 6, wng_db)
        assert pd.prototype_wng_db.min() >= wng_db - 1e-9
        # and it binds somewhere at low frequencies for the tighter bounds
        if wng_db > -20:
            assert np.isclose(pd.prototype_wng_db[0].min(), wng_db, atol=1e-6)
        W = pd.weights_at(looks)
        d = head.transfer(FREQS, looks)
        np.testing.assert_allclose(np.sum(d * W, axis=2), 1.0, atol=1e-9)


def test_weights_are_continuous_in_the_look(head):
    pd = design_rlsfip(head, FREQS, RING, ring_prototypes(15.0), 6)
    phi = 47.3
    w0 = pd.weights(Directions.from_degrees(phi, 90))
    diffs = [np.abs(pd.weights(Directions.from_degrees(phi + h, 90)) - w0).max() / h
             for h in (1e-2, 1e-3, 1e-4)]
    # a polynomial: the difference quotient converges (to the derivative)
    assert abs(diffs[1] - diffs[2]) < 0.02 * diffs[2]
    assert np.isfinite(diffs).all() and diffs[2] > 0


def test_monomial_coefficients_match_the_chebyshev_evaluation(head):
    pd = design_rlsfip(head, FREQS, RING, ring_prototypes(15.0), 6)
    look = Directions.from_degrees(123.4, 90)
    D = pd.coords(look)[0, 0]
    w = np.einsum("k,fkn->fn", D ** pd.exponents[:, 0], pd.coefficients)
    np.testing.assert_allclose(w, pd.weights(look), rtol=0, atol=1e-11)


def test_look_outside_the_steering_range_is_refused(head):
    pd = design_rlsfip(head, FREQS, RING, ring_prototypes(15.0), 6)
    with pytest.raises(ValueError, match=r"outside the steering range.*azimuth 0\.\.180 deg"):
        pd.weights(Directions.from_degrees(270, 90))
    with pytest.raises(ValueError, match=r"theta = 90 deg"):
        pd.weights(Directions.from_degrees(90, 60))
    with pytest.raises(ValueError, match="one plane"):
        design_rlsfip(head, FREQS, RING, Directions.from_degrees([0, 90], [80, 90]), 1)


def test_fir_branches_steer_like_the_fir_of_the_steered_weights(head):
    L, fs = 64, 16000
    f = fir_freqs(L, fs)
    pd = design_rlsfip(head, f, RING, ring_prototypes(30.0), 4)
    h = pd.fir_branches(fs, L)                                  # (K, N, L)
    look = Directions.from_degrees(75.0, 90)
    c = pd.coords(look)[0]
    combined = np.einsum("k,knl->nl", c[0] ** pd.exponents[:, 0], h)
    np.testing.assert_allclose(combined, fir_filters(pd.weights(look), fs, L), atol=1e-12)
    # time-varying steering: y = sum_p D(t)^p y_p(t); at a fixed D it is the plain FIR
    x = np.random.default_rng(0).standard_normal((head.n_mics, 400))
    yk = branch_outputs(h, x)
    y_fixed = steer_output(yk, pd.exponents, c)
    y_ref = branch_outputs(combined[None], x)[0]
    np.testing.assert_allclose(y_fixed, y_ref, atol=1e-10)
    ct = np.stack([np.linspace(-1, 1, yk.shape[1]), np.zeros(yk.shape[1])], 1)
    y_var = steer_output(yk, pd.exponents, ct)
    assert y_var.shape == (yk.shape[1],)
    np.testing.assert_allclose(y_var[-1], steer_output(yk[:, -1:], pd.exponents, ct[-1]))
    with pytest.raises(ValueError, match="fir_freqs"):
        design_rlsfip(head, FREQS, RING, ring_prototypes(30.0), 4).fir_branches(fs, L)


def test_registry_steers_one_memoised_design(head):
    f = fir_freqs(32, 16000)
    tf = default_transfer(head)
    params = dict(order=4, prototype_step_deg=30.0)
    w1 = design_weights("rlsfip_1d", head, f, Directions.from_degrees(30, 90), **params)
    des = steered_design(head, f, tf, "1d", **{**method_params("rlsfip_1d"), **params})
    w2 = design_weights("rlsfip_1d", head, f, Directions.from_degrees(150, 90), **params)
    again = steered_design(head, f, tf, "1d", **{**method_params("rlsfip_1d"), **params})
    assert again is des                                         # not redesigned
    np.testing.assert_array_equal(w1, des.weights(Directions.from_degrees(30, 90)))
    np.testing.assert_array_equal(w2, des.weights(Directions.from_degrees(150, 90)))
    with pytest.raises(ValueError, match="steering range"):
        design_weights("rlsfip_1d", head, f, Directions.from_degrees(200, 90), **params)


def _judge(head, design, looks):
    """(objective, largest |d_i^T w_i - 1|, lowest prototype WNG in dB) of a design,
    recomputed from its coefficients (not from the solver's report)."""
    W = design.weights_at(looks)
    d = head.transfer(design.freqs_hz, looks)
    G = head.transfer(design.freqs_hz, RING)
    B = np.stack([desired_response(RING, looks[i]) for i in range(looks.n)], axis=1)
    obj = quad_objective(gram(G), prototype_rhs(G, B), float(np.sum(B ** 2)), W)
    resp = np.sum(d * W, axis=2)
    wng = 10 * np.log10(np.abs(resp) ** 2 / np.sum(np.abs(W) ** 2, axis=2))
    return obj, np.abs(resp - 1).max(), wng.min()


def test_direct_solver_is_the_optimum_where_no_wng_bound_binds(head):
    # 3 and 6 kHz, -20 dB: the bound is inactive (fast solver: every multiplier below
    # 1e-12, measured 1.4e-14), so the closed form is the RLSFIP optimum; judged by the
    # objective and the constraints of each solution, against cvxpy/Clarabel and the
    # fast solver
    looks = ring_prototypes(15.0)
    f = np.array([3000.0, 6000.0])
    sols = {s: design_rlsfip(head, f, RING, looks, 6, -20.0, solver=s)
            for s in ("direct", "fast", "cvxpy")}
    assert np.all(sols["fast"].mu < 1e-12) and np.all(sols["direct"].mu == 0)
    judged = {s: _judge(head, d, looks) for s, d in sols.items()}
    for s in ("direct", "fast"):
        obj, viol, wng = judged[s]
        assert viol < 1e-12 and wng >= -20.0 - 1e-9              # measured 5e-15
        # measured: all three objectives agree to 1.4e-15 relative
        np.testing.assert_allclose(obj, judged["cvxpy"][0], rtol=1e-11)
    assert judged["cvxpy"][1] < 1e-9                             # Clarabel: 1.3e-15


def test_direct_solver_loading_is_feasible_and_bounds_the_optimum(head):
    # 300 and 1000 Hz at -5 dB: bounds bind, the uniform loading restores them all;
    # its objective lies above the exact optimum (one multiplier per prototype), by
    # a measured 2.8 % (300 Hz) and 5.7 % (1 kHz)
    looks = ring_prototypes(15.0)
    f = np.array([300.0, 1000.0])
    direct = design_rlsfip(head, f, RING, looks, 6, -5.0, solver="direct")
    fast = design_rlsfip(head, f, RING, looks, 6, -5.0, solver="fast")
    assert np.all(direct.mu > 0) and direct.feasible.all()
    obj, viol, wng = _judge(head, direct, looks)
    # measured: violation 2e-15, the binding WNG at the bound (the search meets it)
    assert viol < 1e-12 and -5.0 - 1e-9 <= wng < -5.0 + 1e-3
    assert np.all(obj >= fast.objective * (1 - 1e-12))
    assert np.all(obj <= fast.objective * 1.08)


def test_direct_design_does_not_amplify_rounding_of_the_transfer_functions():
    """rlsfip_1d (the direct solver, its defaults) from transfer functions moved by 1e-14
    relative, the size by which OpenBLAS's Haswell and SandyBridge kernels computed the
    default head's apart: the coefficients move by at most 5e-5 relative. Measured on
    these 40 frequencies: 1.0e-5 (2.73 kHz); with the former pivot threshold 1e-14 and
    the loading search stopping anywhere within 0.1 % of its bound, 8.4e-2 (2.88 kHz;
    the two kernels' own transfer functions moved the design's DI by up to 0.27 dB)."""
    from sim.head import default_head

    head = default_head()
    freqs = np.linspace(200.0, 6000.0, 40)
    exact = default_transfer(head)

    def moved(f, d):
        rng = np.random.default_rng(len(f) * 7919 + d.n)
        g = exact(f, d)
        return g * (1 + 1e-14 * rng.standard_normal(g.shape))

    from beamforming.polynomial_methods import clear_memo

    a = steered_design(head, freqs, exact, "1d", **method_params("rlsfip_1d"))
    clear_memo()                                   # the memo knows the head, not transfer
    b = steered_design(head, freqs, moved, "1d", **method_params("rlsfip_1d"))
    clear_memo()
    scale = np.abs(a.coefficients).max(axis=(1, 2))
    rel = np.abs(a.coefficients - b.coefficients).max(axis=(1, 2)) / scale
    assert rel.max() < 5e-5, (freqs[np.argmax(rel)], rel.max())
    assert np.all(a.prototype_wng_db >= a.wng_bound_db - 1e-6)


def _off_prototype_targets(head, method, freqs, looks, fixed_every):
    """The design targets (beamforming.polynomial_measures.target_summary) of a
    registered polynomial method at its defaults, at looks between its prototypes."""
    from beamforming.polynomial_measures import fixed_di, steering_measures, target_summary
    from beamforming.polynomial_methods import design_of

    p = method_params(method)
    des, grid = design_of(method, head, freqs, default_transfer(head))
    plane = method == "rlsfip_1d"
    G = head.transfer(freqs, grid)
    m = steering_measures(des, head, looks, grid, G=G, fixed_every=looks.n + 1, plane=plane)
    ref = fixed_di(head, freqs, grid, G, looks, fixed_every, p["wng_db"],
                   p["beamwidth_deg"], plane=plane)
    return target_summary(m, freqs, p["wng_db"], fixed_di_db=ref)


def test_rlsfip_1d_meets_the_targets_between_its_prototypes(head):
    # every 1 deg off the 5-deg prototypes; the full run (513 frequencies, every
    # 0.5 deg, benchmarks/polynomial_sweep.py --fir-freqs) measured 0.006 dB,
    # -20.31 dB and 0.19 dB: these 25 frequencies 0.005 dB, -20.28 dB, 0.18 dB
    freqs = np.linspace(300.0, 7500.0, 25)
    az = np.setdiff1d(np.arange(0.0, 181.0), np.arange(0.0, 181.0, 5.0))
    looks = Directions.from_degrees(az, np.full(az.size, 90.0))
    s = _off_prototype_targets(head, "rlsfip_1d", freqs, looks, 1)
    assert s["max_distortion_db"] <= 0.01
    assert s["min_wng_db"] >= -20.4
    assert s["max_mean_di_loss_db"] <= 0.25
    assert np.all(np.isfinite(s["mean_di_loss_db"]))


def test_rlsfip_2d_meets_the_targets_between_its_prototypes(head):
    # halfway between the 5-deg azimuths and the 8-deg rings (the worst places);
    # full run (513 frequencies, 2.5-deg grid): 0.26 dB, -20.04 dB, 0.10 dB; these 13
    # frequencies: 0.22 dB, -19.97 dB, 0.09 dB
    freqs = np.linspace(300.0, 7500.0, 13)
    aa, tt = np.meshgrid(np.arange(2.5, 180.0, 5.0), np.arange(74.0, 110.0, 8.0),
                         indexing="ij")
    looks = Directions.from_degrees(aa.ravel(), tt.ravel())
    s = _off_prototype_targets(head, "rlsfip_2d", freqs, looks, 3)
    assert s["max_distortion_db"] <= 0.3
    assert s["min_wng_db"] >= -20.1
    assert s["max_mean_di_loss_db"] <= 0.15


def test_more_prototypes_than_unknowns_is_refused(head):
    # order 1 on N = 12 microphones: 24 unknowns, 25 distortionless constraints
    with pytest.raises(ValueError, match="more distortionless constraints than the 24"):
        design_rlsfip(head, FREQS, RING, ring_prototypes(7.5), 1, solver="direct")
