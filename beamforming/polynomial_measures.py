"""How a polynomial design behaves between its prototypes.

For looks anywhere in the steering range (every 1 deg on the ring, a grid in 2-D) the
polynomial's weights are evaluated against the head's own transfer functions:

* distortionless error ``|B(look)|`` in dB, ``B = d^T w`` (0 dB at the prototypes);
* WNG (the bound holds only at the prototypes: how far it drops between them);
* DI against a spherically isotropic field (:func:`beamforming.measures.directivity_index`),
  or, with ``plane=True`` (the 1-D designs), the in-plane DI against a cylindrically
  isotropic field on the design ring, ``|B(look)|^2 / mean_m |B_m|^2`` over the ring;
* beampattern error against the fixed RLSFI design for that look,
  ``10 log10(sum_m |B_poly - B_fixed|^2 / sum_m |B_fixed|^2)`` over the design grid.

The fixed designs are exact (:func:`beamforming.rlsfi_fast.solve_rlsfi_fast`) and share one
``G^H G``; the beampattern error is computed for every ``fixed_every``-th look only.
"""

from __future__ import annotations

import numpy as np

from beamforming.desired import desired_response
from beamforming.measures import diffuse_matrix
from beamforming.rlsfi_fast import gram, solve_rlsfi_fast
from sim.geometry import Directions, sphere_grid

__all__ = ["steering_measures", "ring_looks", "grid_looks", "summarise", "fixed_weights",
           "fixed_di", "target_summary", "DISTORTION_BAND_HZ", "DI_BAND_HZ"]

#: Bands of the design targets: distortionless error and WNG, and the mean DI.
DISTORTION_BAND_HZ = (300.0, 7500.0)
DI_BAND_HZ = (300.0, 5000.0)


def ring_looks(design, step_deg: float = 1.0) -> Directions:
    """Looks every ``step_deg`` over the azimuth range, at the range's lowest polar
    angle for 1-D designs or at every polar angle of :func:`grid_looks` in 2-D."""
    lo, hi = design.steering.azimuth_deg
    az = np.arange(lo, hi + 1e-9, step_deg)
    th = design.steering.theta_deg[0]
    return Directions.from_degrees(az, np.full(az.size, th))


def grid_looks(design, az_step_deg: float = 5.0, theta_step_deg: float = 5.0) -> Directions:
    """A (phi, theta) grid of looks over the whole steering range."""
    (a0, a1), (t0, t1) = design.steering.azimuth_deg, design.steering.theta_deg
    az = np.arange(a0, a1 + 1e-9, az_step_deg)
    th = np.arange(t0, t1 + 1e-9, theta_step_deg) if t1 > t0 else np.array([t0])
    aa, tt = np.meshgrid(az, th, indexing="ij")
    return Directions.from_degrees(aa.ravel(), tt.ravel())


def steering_measures(design, head, looks: Directions, grid: Directions, *,
                      transfer=None, G=None, beamwidth_deg: float = 20.0,
                      fixed_every: int = 5, di_grid: Directions | None = None,
                      G_di=None, plane: bool = False) -> dict:
    """Measures of ``design`` steered to each of ``looks``.

    Parameters
    ----------
    design : PolynomialDesign
    head : HeadModel
    looks : Directions
        n looks inside the steering range.
    grid : Directions
        The design grid (for the beampattern error against the fixed designs).
    transfer : callable, optional
        ``(freqs_hz, directions) -> (F, M, N)`` instead of ``head.transfer``.
    G : ndarray, shape (F, M, N), optional
        Transfers of ``grid``.
    beamwidth_deg : float
        Desired response of the fixed designs (the polynomial's own).
    fixed_every : int
        Beampattern error for every this-many-th look (NaN elsewhere).
    di_grid, G_di : optional
        Full-sphere quadrature grid for the DI (default ``sphere_grid(5)``) and its
        transfers (not used with ``plane``).
    plane : bool
        DI in the plane of ``grid`` (a ring of equal weights) instead of the sphere.

    Returns
    -------
    dict
        ``looks``; ``distortion_db``, ``wng_db``, ``di_db``, ``pattern_error_db``
        (each (F, n)); ``fixed_wng_db`` and ``fixed_di_db`` (F, n) of the fixed designs
        (NaN where not computed).
    """
    f = design.freqs_hz
    tf = (lambda fr, d: np.asarray(head.transfer(fr, d))) if transfer is None else transfer
    d = tf(f, looks)                                                     # (F, n, N)
    W = design.weights_at(looks)                                         # (F, n, N)
    resp = np.sum(d * W, axis=2)
    ww = np.sum(np.abs(W) ** 2, axis=2)
    G = tf(f, grid) if G is None else G
    A = gram(G)
    Cd = _noise_field(A, grid, plane, lambda g: tf(f, g), di_grid, G_di)
    den = np.einsum("fin,fnk,fik->fi", W.conj(), Cd, W).real
    n = looks.n
    perr = np.full((f.size, n), np.nan)
    fwng = np.full((f.size, n), np.nan)
    fdi = np.full((f.size, n), np.nan)
    gamma = 10 ** (design.wng_bound_db / 10)
    for i in range(0, n, max(int(fixed_every), 1)):
        wf, num, fdi[:, i] = _fixed_look(G, A, grid, looks[i], d[:, i], gamma, beamwidth_deg,
                                         Cd)
        Bp = np.matmul(G, W[:, i, :, None])[..., 0]
        Bf = np.matmul(G, wf[:, :, None])[..., 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            perr[:, i] = 10 * np.log10(np.sum(np.abs(Bp - Bf) ** 2, axis=1)
                                       / np.sum(np.abs(Bf) ** 2, axis=1))
            fwng[:, i] = 10 * np.log10(num / np.sum(np.abs(wf) ** 2, axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        return dict(looks=looks, distortion_db=20 * np.log10(np.abs(resp)),
                    wng_db=10 * np.log10(np.abs(resp) ** 2 / ww),
                    di_db=10 * np.log10(np.abs(resp) ** 2 / den),
                    pattern_error_db=perr, fixed_wng_db=fwng, fixed_di_db=fdi)


def _noise_field(A, grid, plane, transfer_of, di_grid, G_di):
    """The DI's noise matrix (F, N, N): the design ring's mean ``A / M`` (``plane``)
    or the spherically isotropic :func:`beamforming.measures.diffuse_matrix`."""
    if plane:
        return A / grid.n
    di_grid = sphere_grid(5.0) if di_grid is None else di_grid
    return diffuse_matrix(transfer_of(di_grid) if G_di is None else G_di, di_grid)


def fixed_di(head, freqs_hz, grid, G, looks: Directions, every: int, wng_db: float,
             beamwidth_deg: float, *, plane: bool, transfer=None, di_grid=None,
             G_di=None) -> np.ndarray:
    """DI (dB, shape (F, n)) of the fixed RLSFI design of every ``every``-th look (NaN
    at the others), with the noise field of :func:`steering_measures`."""
    f = np.asarray(freqs_hz, float)
    tf = (lambda fr, d: np.asarray(head.transfer(fr, d))) if transfer is None else transfer
    A = gram(G)
    Cd = _noise_field(A, grid, plane, lambda g: tf(f, g), di_grid, G_di)
    d = tf(f, looks)
    gamma = 10 ** (wng_db / 10)
    out = np.full((f.size, looks.n), np.nan)
    for i in range(0, looks.n, max(int(every), 1)):
        out[:, i] = _fixed_look(G, A, grid, looks[i], d[:, i], gamma, beamwidth_deg, Cd)[2]
    return out


def _fixed_look(G, A, grid, look, d, gamma, beamwidth_deg, Cd):
    """The fixed design of one look: weights (F, N), ``|d^T w|^2`` (F,) and DI (dB, F)
    against the noise matrix Cd."""
    wf = fixed_weights(G, A, desired_response(grid, look, beamwidth_deg), d, gamma)
    num = np.abs(np.sum(d * wf, axis=1)) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        di = 10 * np.log10(num / np.einsum("fn,fnk,fk->f", wf.conj(), Cd, wf).real)
    return wf, num, di


def target_summary(m: dict, freqs_hz, wng_bound_db: float, fixed_di_db=None,
                   distortion_band_hz=DISTORTION_BAND_HZ, di_band_hz=DI_BAND_HZ) -> dict:
    """The design targets over the looks of ``m`` (:func:`steering_measures`).

    Returns ``max_distortion_db`` (largest ``|20 log10 |d^T w||`` over the looks and
    ``distortion_band_hz``), ``min_wng_db`` (lowest WNG there), ``mean_di_loss_db``
    (n,) (per look, the mean over ``di_band_hz`` of the fixed design's DI minus the
    polynomial's, in dB; NaN where no fixed design was computed),
    ``max_mean_di_loss_db`` and ``worst_di_look_deg`` (its look's azimuth, polar
    angle). ``fixed_di_db`` (F, n) replaces ``m["fixed_di_db"]``.
    """
    f = np.asarray(freqs_hz)
    kd = (f >= distortion_band_hz[0]) & (f <= distortion_band_hz[1])
    ki = (f >= di_band_hz[0]) & (f <= di_band_hz[1])
    ref = m["fixed_di_db"] if fixed_di_db is None else fixed_di_db
    loss = np.mean(ref[ki] - m["di_db"][ki], axis=0)
    j = int(np.nanargmax(loss))
    looks = m["looks"]
    return dict(max_distortion_db=float(np.max(np.abs(m["distortion_db"][kd]))),
                min_wng_db=float(np.min(m["wng_db"][kd])),
                max_wng_drop_db=float(wng_bound_db - np.min(m["wng_db"][kd])),
                mean_di_loss_db=loss, max_mean_di_loss_db=float(loss[j]),
                worst_di_look_deg=(float(looks.azimuth_deg[j]), float(looks.theta_deg[j])))


def fixed_weights(G, A, b, d, gamma):
    """The fixed RLSFI weights for one look (exact solver; delay-and-sum where the bound
    exceeds the achievable WNG, as the registry's designs do)."""
    dd = np.sum(np.abs(d) ** 2, axis=1)
    ok = gamma <= dd
    w = d.conj() / dd[:, None]
    if ok.any():
        w[ok] = solve_rlsfi_fast(G[ok], b, d[ok], gamma, A=A[ok])[0]
    return w


def summarise(m: dict, freqs_hz, band_hz=(300.0, 8000.0), wng_bound_db=-20.0) -> dict:
    """Worst cases over the looks and the frequencies inside ``band_hz``."""
    k = (np.asarray(freqs_hz) >= band_hz[0]) & (np.asarray(freqs_hz) <= band_hz[1])
    dist = m["distortion_db"][k]
    return dict(max_distortion_db=float(np.nanmax(np.abs(dist))),
                min_wng_db=float(np.nanmin(m["wng_db"][k])),
                max_wng_drop_db=float(wng_bound_db - np.nanmin(m["wng_db"][k])),
                max_pattern_error_db=float(np.nanmax(m["pattern_error_db"][k])),
                median_pattern_error_db=float(np.nanmedian(m["pattern_error_db"][k])),
                max_di_loss_db=float(np.nanmax(m["fixed_di_db"][k] - m["di_db"][k])))
