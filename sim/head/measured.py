"""A rigid-sphere head from measured microphone positions (a CSV file).

The file has columns ``x_m``, ``y_m``, ``z_m`` (metres, head frame: looking along +y, z
up, left = -x) and optionally ``mic`` (a label per microphone); the rows give the
microphones in order. A sphere is fitted to the positions and the microphones are placed
on it in the file's order, in the head frame translated to the fitted centre.

Fit: the algebraic (linear) least-squares fit ``|p|^2 = 2 c.p + (r^2 - |c|^2)`` is exact
for points on a sphere and needs no starting point, but it minimises the residual of
``|p - c|^2 - r^2``, which weights each microphone by its distance and is biased for noisy
points. It starts :func:`scipy.optimize.least_squares` on the geometric residuals
``|p - c| - r`` (each microphone's distance from the sphere, in metres): that is the fit
whose residuals are the "within x mm of a sphere" of a data sheet.

A file with two microphones closer than :data:`MIN_MIC_SPACING_M` (a row listed twice)
or a microphone at the origin (the head's centre) is refused by :func:`read_positions`.

Placement of a microphone that is not on the fitted sphere (``placement``):

* ``"project"`` (the default): moved radially onto the sphere of the fitted radius. The
  real microphones sit flush on the head's rigid surface; so do the projected ones, with
  the surface's pressure build-up; each moves by its residual (a few mm; a fit that
  would move one by more than :data:`MAX_FIT_RESIDUAL_M` is refused, naming it).
* ``"exact"``: left where it is, and the field evaluated at its own radius (the series
  outside the sphere, :mod:`sim.head.sphere_radial`). The series needs ``r >= a``, so the
  sphere is the largest one about the fitted centre with every microphone outside it
  (radius = the nearest microphone's distance): the microphones above it sit in the air.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from sim.geometry import SPEED_OF_SOUND, Directions
from sim.head.sphere import DEFAULT_SOURCE_DISTANCE, RigidSphereHead

__all__ = ["PLACEMENTS", "MAX_EXTENT_M", "MIN_MIC_SPACING_M", "MAX_FIT_RESIDUAL_M", "PositionsFile", "SphereFit", "read_positions",
           "fit_sphere", "fit_sphere_algebraic", "sphere_head_from_positions",
           "measured_head"]

#: How a microphone off the fitted sphere is placed (see the module docstring).
PLACEMENTS = ("project", "exact")
#: Largest coordinate a head-mounted microphone may have, m (larger: not a head array).
MAX_EXTENT_M = 1.0
#: Closest two microphones may be, m: nearer than this they are one microphone listed
#: twice (a copied row) or a typing error (the study's array: 12.7 mm apart at the least).
MIN_MIC_SPACING_M = 1e-3
#: Farthest the fit may move a microphone onto the sphere (``placement="project"``), m.
#: The docs promise "a few millimetres": the study's EARS array is within 3.95 mm of its
#: fitted sphere; a microphone farther off is a wrong row or a head that is no sphere.
MAX_FIT_RESIDUAL_M = 5e-3
#: Columns of a positions file.
_COLUMNS = ("x_m", "y_m", "z_m")


@dataclass(frozen=True)
class PositionsFile:
    """Microphone positions read from a CSV file.

    Attributes: ``path``; ``positions_m`` (N, 3) metres in the file's frame; ``labels``
    (N,) the ``mic`` column as text (``"1" .. "N"`` without one)."""

    path: Path
    positions_m: np.ndarray
    labels: tuple[str, ...]


@dataclass(frozen=True)
class SphereFit:
    """A sphere fitted to points: ``centre_m`` (3,), ``radius_m``, ``residuals_m`` (N,)
    = distance of each point from the centre minus the radius (m)."""

    centre_m: np.ndarray
    radius_m: float
    residuals_m: np.ndarray

    @property
    def max_abs_m(self) -> float:
        """Largest distance of a point from the sphere, m."""
        return float(np.max(np.abs(self.residuals_m)))

    @property
    def rms_m(self) -> float:
        """Root-mean-square distance of the points from the sphere, m."""
        return float(np.sqrt(np.mean(self.residuals_m ** 2)))


def read_positions(path) -> PositionsFile:
    """Read a positions CSV (columns ``x_m, y_m, z_m``, optional ``mic``).

    Raises ValueError with one line naming the file and the column or row at fault."""
    import pandas as pd

    path = Path(path)
    try:
        df = pd.read_csv(path, comment="#", skipinitialspace=True)
    except FileNotFoundError:
        raise ValueError(f"{path}: positions file not found") from None
    except (OSError, UnicodeDecodeError, pd.errors.ParserError,
            pd.errors.EmptyDataError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{path}: not a readable CSV file ({msg})") from None
    df.columns = [str(c).strip() for c in df.columns]
    missing = [c for c in _COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"{path}: column{'s' * (len(missing) > 1)} {', '.join(missing)} "
                         f"missing (need x_m, y_m, z_m "
                         f"in metres, optional mic; found {', '.join(df.columns) or 'none'})")
    pos = np.empty((len(df), 3))
    for j, col in enumerate(_COLUMNS):
        vals = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(vals) | (np.abs(vals) > MAX_EXTENT_M))
        if bad.size:
            i = int(bad[0])
            v = df[col].iloc[i]
            v = repr(v) if isinstance(v, str) else f"{float(v):g}"
            raise ValueError(f"{path}: column {col}, row {i + 1}: {v} is not "
                             f"a coordinate in metres within +-{MAX_EXTENT_M:g} m")
        pos[:, j] = vals
    if len(df) < 4:
        raise ValueError(f"{path}: {len(df)} microphones; a sphere fit needs at least 4 "
                         "positions not on one plane")
    labels = (tuple(str(v) for v in df["mic"]) if "mic" in df.columns
              else tuple(str(i + 1) for i in range(len(df))))
    _check_spacing(path, pos, labels)
    return PositionsFile(path, pos, labels)


def _check_spacing(path, pos: np.ndarray, labels) -> None:
    """Refuse a microphone at the origin (the head's centre) and two microphones closer
    than :data:`MIN_MIC_SPACING_M` (coincident: one row listed twice)."""
    at_origin = np.flatnonzero(np.linalg.norm(pos, axis=1) < MIN_MIC_SPACING_M)
    if at_origin.size:
        i = int(at_origin[0])
        raise ValueError(f"{path}: row {i + 1} (mic {labels[i]}) is at the origin "
                         f"{pos[i].tolist()} m, the head's centre; give every microphone's "
                         "position on the head's surface")
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    d[np.tril_indices(len(pos))] = np.inf
    i, j = np.unravel_index(int(np.argmin(d)), d.shape)
    if d[i, j] < MIN_MIC_SPACING_M:
        raise ValueError(f"{path}: rows {i + 1} and {j + 1} (mics {labels[i]} and "
                         f"{labels[j]}) are {1e3 * d[i, j]:.3g} mm apart, closer than "
                         f"{1e3 * MIN_MIC_SPACING_M:g} mm: one microphone listed twice? "
                         "Give each microphone once")


def check_fit(fit: "SphereFit", labels, where: str) -> None:
    """Refuse a sphere fit that would move a microphone by more than
    :data:`MAX_FIT_RESIDUAL_M` (``placement="project"``), naming the microphone."""
    k = int(np.argmax(np.abs(fit.residuals_m)))
    if abs(fit.residuals_m[k]) > MAX_FIT_RESIDUAL_M:
        raise ValueError(f"{where}: mic {labels[k]} is {1e3 * abs(fit.residuals_m[k]):.1f} mm "
                         f"off the fitted sphere (r = {1e3 * fit.radius_m:.1f} mm), more than "
                         f"the {1e3 * MAX_FIT_RESIDUAL_M:g} mm the fit may move a "
                         "microphone; correct its row, or pass placement 'exact' to keep "
                         "the microphones where they are")


def _fit_of(points: np.ndarray, centre: np.ndarray, radius: float) -> SphereFit:
    return SphereFit(centre, float(radius), np.linalg.norm(points - centre, axis=1) - radius)


def fit_sphere_algebraic(points) -> SphereFit:
    """Linear least-squares sphere (centre, radius) through (N, 3) points, N >= 4."""
    p = np.asarray(points, dtype=float)
    a = np.column_stack([2 * p, np.ones(len(p))])
    sol, _, rank, _ = np.linalg.lstsq(a, np.sum(p ** 2, axis=1), rcond=None)
    if rank < 4:
        raise ValueError("the positions lie on one plane (or line): no sphere fits them")
    centre = sol[:3]
    return _fit_of(p, centre, float(np.sqrt(sol[3] + centre @ centre)))


def fit_sphere(points) -> SphereFit:
    """Geometric least-squares sphere: minimises ``sum (|p_i - c| - r)^2`` over ``c, r``
    (:func:`scipy.optimize.least_squares`, started from :func:`fit_sphere_algebraic`)."""
    p = np.asarray(points, dtype=float)
    start = fit_sphere_algebraic(p)
    res = least_squares(lambda v: np.linalg.norm(p - v[:3], axis=1) - v[3],
                        np.r_[start.centre_m, start.radius_m], xtol=1e-15, ftol=1e-15,
                        gtol=1e-15)
    v = _polish(p, res.x)
    return _fit_of(p, v[:3], abs(float(v[3])))


#: Gauss-Newton steps that polish the fit (:func:`_polish`).
_POLISH_STEPS = 8


def _polish(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Gauss-Newton steps from ``least_squares``' answer ``v`` (centre, radius).

    Why: the minimum is flat, so ``least_squares`` stops near it, and where depends on
    rounding (the EARS fit's centre moved by 1.0e-10 m when polished): OpenBLAS's
    Haswell and SandyBridge kernels gave radii 5e-13 apart and microphone directions
    8e-11 apart, which the sphere series turned into transfer functions 1e-9 apart,
    and the fwSegSNR into 1e-4 dB. Gauss-Newton converges to the minimum itself (linearly, at the rate of
    the residuals over the radius, about 1e-2 here), so these steps leave only the
    rounding of the last one.
    """
    v = np.array(v, dtype=float)
    for _ in range(_POLISH_STEPS):
        d = p - v[:3]
        dist = np.linalg.norm(d, axis=1)
        jac = np.column_stack([-d / dist[:, None], -np.ones(len(p))])
        v = v - np.linalg.lstsq(jac, dist - v[3], rcond=None)[0]
    return v


def sphere_head_from_positions(points, *, placement: str = "project",
                               radius_m: float | None = None,
                               source_distance: float | None = DEFAULT_SOURCE_DISTANCE,
                               c: float = SPEED_OF_SOUND, layout: str = ""
                               ) -> RigidSphereHead:
    """A :class:`RigidSphereHead` fitted to (N, 3) microphone positions (metres).

    The head frame is the positions' frame translated to the fitted centre; the
    microphones keep their order. ``radius_m`` replaces the fitted radius (the
    microphones keep their directions from the fitted centre; with ``"exact"`` it must
    not exceed the nearest microphone's distance). See the module docstring for
    ``placement``.
    """
    if placement not in PLACEMENTS:
        raise ValueError(f"placement must be one of {', '.join(PLACEMENTS)} (got "
                         f"{placement!r})")
    p = np.asarray(points, dtype=float)
    fit = fit_sphere(p)
    if placement == "project":
        check_fit(fit, [str(i + 1) for i in range(len(p))], "microphone positions")
    rel = p - fit.centre_m
    dirs = Directions.from_vectors(rel)
    if placement == "project":
        return RigidSphereHead(fit.radius_m if radius_m is None else radius_m, dirs,
                               source_distance, c, layout=layout)
    radii = np.linalg.norm(rel, axis=1)
    return RigidSphereHead(float(radii.min()) if radius_m is None else radius_m, dirs,
                           source_distance, c, mic_radii=radii, layout=layout)


def measured_head(path, *, placement: str = "project", radius_m: float | None = None,
                  source_distance: float | None = DEFAULT_SOURCE_DISTANCE,
                  c: float = SPEED_OF_SOUND, name: str | None = None) -> RigidSphereHead:
    """:func:`sphere_head_from_positions` of a positions file (:func:`read_positions`);
    the head's ``layout`` names the file (or ``name``), the fit and the placement."""
    pf = read_positions(path)
    try:
        fit = fit_sphere(pf.positions_m)
    except ValueError as exc:
        raise ValueError(f"{pf.path}: {exc}") from None
    if placement == "project":
        check_fit(fit, pf.labels, str(pf.path))
    layout = (f"{name or pf.path.name}: fitted r = {1e3 * fit.radius_m:.1f} mm, mics within "
              f"{1e3 * fit.max_abs_m:.1f} mm, {placement}")
    return sphere_head_from_positions(pf.positions_m, placement=placement, radius_m=radius_m,
                                      source_distance=source_distance, c=c, layout=layout)
