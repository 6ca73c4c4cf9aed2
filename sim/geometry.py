"""Directions, direction grids and the angle conventions of headroom.

This module is the single place where the physical conventions are defined; every
other module imports them from here.

Conventions
-----------
* SI units inside the code (metres, seconds, hertz, radians). Degrees appear only at
  the edges: YAML scenarios, reports, command lines and ``*_deg`` helpers.
* Azimuth ``phi`` is measured in the horizontal plane from +x towards +y.
* ``theta`` is the polar angle measured from +z: ``theta = pi/2`` (90 deg) is the
  horizontal plane, ``theta = 73 deg`` lies 17 deg above it.
* A direction is the direction *from the head towards the source* (direction of
  arrival), as a unit vector ``(sin t cos p, sin t sin p, cos t)``.
* The head is centred at the origin of its own frame and faces +y
  (``phi = 90 deg, theta = 90 deg``); its left ear side is -x (``phi = 180 deg``).
* SOFA (AES69) files use a listener facing +x with azimuth counter-clockwise towards
  the left ear and elevation above the horizontal plane. Hence
  ``phi = azimuth_sofa + 90 deg`` and ``theta = 90 deg - elevation_sofa``.
* Arrays of transfer functions are ordered (frequency, direction, microphone).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "SPEED_OF_SOUND",
    "DEFAULT_FS",
    "Directions",
    "from_degrees",
    "from_vectors",
    "from_sofa",
    "sphere_grid",
    "ring_grid",
    "fibonacci_grid",
    "great_circle_angle",
    "rotation_matrix",
    "FRONT",
]

#: Speed of sound in air at about 20 degC, m/s. Used by every model unless overridden.
SPEED_OF_SOUND = 343.0
#: Default sampling rate in Hz (the study's).
DEFAULT_FS = 16000


def _as_1d(x, name: str) -> np.ndarray:
    a = np.atleast_1d(np.asarray(x, dtype=float))
    if a.ndim != 1:
        raise ValueError(f"{name} must be a scalar or a 1-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


@dataclass(frozen=True, eq=False)
class Directions:
    """A set of M directions on the unit sphere.

    Parameters
    ----------
    phi : array_like, shape (M,)
        Azimuth in radians, from +x towards +y.
    theta : array_like, shape (M,)
        Polar angle in radians from +z, in [0, pi].
    weights : array_like, shape (M,), optional
        Quadrature weights in steradians (they sum to 4*pi for a full-sphere grid and
        to 2*pi, the length of the unit circle, for a ring). ``None`` if the set is not
        a quadrature grid.

    Examples
    --------
    >>> from sim.geometry import Directions
    >>> d = Directions.from_degrees([0, 90], [90, 90])
    >>> d.vectors.round(6)
    array([[1., 0., 0.],
           [0., 1., 0.]])
    """

    phi: np.ndarray
    theta: np.ndarray
    weights: np.ndarray | None = field(default=None)

    def __post_init__(self):
        phi = _as_1d(self.phi, "phi")
        theta = _as_1d(self.theta, "theta")
        if phi.shape != theta.shape:
            raise ValueError(
                f"phi and theta must have the same length, got {phi.size} and {theta.size}"
            )
        eps = 1e-9
        if np.any(theta < -eps) or np.any(theta > np.pi + eps):
            raise ValueError(
                "theta is the polar angle from +z and must lie in [0, pi] rad "
                f"(0..180 deg); got values in [{theta.min():.4g}, {theta.max():.4g}] rad"
            )
        object.__setattr__(self, "phi", np.mod(phi, 2 * np.pi))
        object.__setattr__(self, "theta", np.clip(theta, 0.0, np.pi))
        if self.weights is not None:
            w = _as_1d(self.weights, "weights")
            if w.shape != phi.shape:
                raise ValueError("weights must have one entry per direction")
            if np.any(w < 0):
                raise ValueError("quadrature weights must be non-negative")
            object.__setattr__(self, "weights", w)

    # -- constructors ---------------------------------------------------------
    @classmethod
    def from_degrees(cls, azimuth_deg, theta_deg, weights=None) -> "Directions":
        """Directions from azimuth and polar angle in degrees (our convention)."""
        return cls(np.deg2rad(_as_1d(azimuth_deg, "azimuth_deg")),
                   np.deg2rad(_as_1d(theta_deg, "theta_deg")), weights)

    @classmethod
    def from_vectors(cls, vectors) -> "Directions":
        """Directions of (M, 3) vectors (need not be unit length, must be non-zero)."""
        v = np.atleast_2d(np.asarray(vectors, dtype=float))
        if v.ndim != 2 or v.shape[1] != 3:
            raise ValueError(f"vectors must have shape (M, 3), got {v.shape}")
        r = np.linalg.norm(v, axis=1)
        if np.any(r == 0):
            raise ValueError("a zero vector has no direction")
        theta = np.arccos(np.clip(v[:, 2] / r, -1.0, 1.0))
        phi = np.arctan2(v[:, 1], v[:, 0])
        return cls(phi, theta)

    @classmethod
    def from_sofa(cls, azimuth_deg, elevation_deg) -> "Directions":
        """Directions from SOFA spherical coordinates (listener facing +x).

        SOFA azimuth 0 (straight ahead) becomes our phi = 90 deg and SOFA azimuth 90
        (the left ear side) our phi = 180 deg; elevation e becomes theta = 90 - e.
        """
        az = _as_1d(azimuth_deg, "azimuth_deg")
        el = _as_1d(elevation_deg, "elevation_deg")
        if np.any(np.abs(el) > 90 + 1e-9):
            raise ValueError("SOFA elevation must lie in [-90, 90] deg")
        return cls.from_degrees(az + 90.0, 90.0 - el)

    # -- views ----------------------------------------------------------------
    def __len__(self) -> int:
        return self.phi.size

    @property
    def n(self) -> int:
        """Number of directions M."""
        return self.phi.size

    @property
    def vectors(self) -> np.ndarray:
        """Unit vectors, shape (M, 3)."""
        st = np.sin(self.theta)
        return np.stack([st * np.cos(self.phi), st * np.sin(self.phi), np.cos(self.theta)], axis=1)

    @property
    def azimuth_deg(self) -> np.ndarray:
        """Azimuth phi in degrees, in [0, 360)."""
        return np.rad2deg(self.phi)

    @property
    def theta_deg(self) -> np.ndarray:
        """Polar angle theta in degrees, in [0, 180]."""
        return np.rad2deg(self.theta)

    def to_sofa(self) -> tuple[np.ndarray, np.ndarray]:
        """SOFA (azimuth, elevation) in degrees, azimuth in [0, 360)."""
        az = np.mod(self.azimuth_deg - 90.0, 360.0)
        el = 90.0 - self.theta_deg
        return az, el

    def __getitem__(self, index) -> "Directions":
        """A subset (integer index, slice or boolean mask); weights are kept."""
        idx = np.arange(self.n)[index]
        idx = np.atleast_1d(idx)
        w = None if self.weights is None else self.weights[idx]
        return Directions(self.phi[idx], self.theta[idx], w)

    def angle_to(self, other: "Directions") -> np.ndarray:
        """Great-circle angles in radians to each of ``other``, shape (self.n, other.n)."""
        return great_circle_angle(self, other)

    def nearest(self, other: "Directions") -> np.ndarray:
        """Index into ``self`` of the direction nearest to each of ``other``, shape (other.n,)."""
        return np.argmax(self.vectors @ other.vectors.T, axis=0)

    def __repr__(self) -> str:
        kind = "quadrature" if self.weights is not None else "no weights"
        return f"Directions(n={self.n}, {kind})"


def from_degrees(azimuth_deg, theta_deg, weights=None) -> Directions:
    """Alias of :meth:`Directions.from_degrees`."""
    return Directions.from_degrees(azimuth_deg, theta_deg, weights)


def from_vectors(vectors) -> Directions:
    """Alias of :meth:`Directions.from_vectors`."""
    return Directions.from_vectors(vectors)


def from_sofa(azimuth_deg, elevation_deg) -> Directions:
    """Alias of :meth:`Directions.from_sofa`."""
    return Directions.from_sofa(azimuth_deg, elevation_deg)


#: The direction the head faces (phi = 90 deg, theta = 90 deg), i.e. +y.
FRONT = Directions.from_degrees(90.0, 90.0)


def sphere_grid(step_deg: float = 5.0) -> Directions:
    """The study's 2-D design grid: an equiangular grid plus both poles.

    phi = 0, step, ..., 360 - step and theta = step, ..., 180 - step, plus the two poles
    once each (stored at phi = 90 deg). For ``step_deg = 5`` that is
    72 * 35 + 2 = 2522 directions.

    The quadrature weights are the areas of the cells around each point: a zone of
    width ``step`` in theta split into equal azimuth sectors, and a polar cap of
    half-angle ``step / 2`` at each pole. They sum to exactly 4*pi and integrate
    smooth functions with the accuracy of the midpoint rule (e.g. the integral of
    cos^2(theta) is within 0.1 % of 4*pi/3 for 5 deg).

    Parameters
    ----------
    step_deg : float
        Grid step in degrees; must divide 180 (and hence 360) into whole steps.

    Returns
    -------
    Directions
        With quadrature weights; the poles come first (north, south).
    """
    n_theta, n_phi = _check_step(step_deg, 180.0), _check_step(step_deg, 360.0)
    step = np.deg2rad(step_deg)
    theta_rings = step * np.arange(1, n_theta)
    phi_ring = step * np.arange(n_phi)
    tt, pp = np.meshgrid(theta_rings, phi_ring, indexing="ij")
    # Zone between theta - step/2 and theta + step/2, split into n_phi sectors.
    w_ring = (2 * np.pi / n_phi) * 2.0 * np.sin(tt) * np.sin(step / 2)
    w_cap = 2 * np.pi * (1 - np.cos(step / 2))
    phi = np.concatenate([[np.pi / 2, np.pi / 2], pp.ravel()])
    theta = np.concatenate([[0.0, np.pi], tt.ravel()])
    weights = np.concatenate([[w_cap, w_cap], w_ring.ravel()])
    return Directions(phi, theta, weights)


def ring_grid(theta_deg: float = 90.0, step_deg: float = 5.0) -> Directions:
    """The 1-D design grid: a ring of constant polar angle.

    Parameters
    ----------
    theta_deg : float
        Polar angle of the ring in degrees (90 = horizontal plane).
    step_deg : float
        Azimuth step in degrees; must divide 360. The default gives 72 directions.

    Returns
    -------
    Directions
        phi = 0, step, ..., 360 - step; weights ``step`` in radians each (summing to
        2*pi, the circumference of the unit circle).
    """
    if not 0.0 <= theta_deg <= 180.0:
        raise ValueError(f"theta_deg must lie in [0, 180], got {theta_deg}")
    n_phi = _check_step(step_deg, 360.0)
    phi = np.deg2rad(step_deg) * np.arange(n_phi)
    return Directions(phi, np.full(n_phi, np.deg2rad(theta_deg)),
                      np.full(n_phi, 2 * np.pi / n_phi))


def fibonacci_grid(n: int) -> Directions:
    """Nearly uniform directions on the sphere (Fibonacci lattice), equal weights 4*pi/n.

    Useful where no grid structure is wanted, e.g. for the directions of a diffuse
    late reverberation tail.
    """
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n}")
    n = int(n)
    k = np.arange(n) + 0.5
    theta = np.arccos(1 - 2 * k / n)
    phi = np.pi * (1 + 5 ** 0.5) * k
    return Directions(phi, theta, np.full(n, 4 * np.pi / n))


def great_circle_angle(a: Directions, b: Directions) -> np.ndarray:
    """Great-circle angles in radians between every pair, shape (a.n, b.n)."""
    va, vb = a.vectors, b.vectors
    # atan2(|a x b|, a.b) keeps full precision for tiny and near-antipodal angles,
    # where arccos of the dot product does not.
    sin = np.linalg.norm(np.cross(va[:, None, :], vb[None, :, :]), axis=-1)
    return np.arctan2(sin, va @ vb.T)


def rotation_matrix(yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """Rotation from the head frame to the room frame, shape (3, 3).

    The head frame is rotated by ``roll`` about its facing axis (+y), then by
    ``pitch`` about its interaural axis (+x, positive tilts the face upwards), then by
    ``yaw`` about +z (positive turns the face from +y towards -x, i.e. to the left).
    All angles in radians. A vector ``v_head`` in the head frame is ``R @ v_head`` in
    the room frame; a room direction is brought into the head frame by ``R.T @ v``.
    """
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    ry = np.array([[cr, 0, sr], [0, 1, 0], [-sr, 0, cr]])
    return rz @ rx @ ry


def _check_step(step_deg: float, span: float) -> int:
    if not np.isfinite(step_deg) or step_deg <= 0:
        raise ValueError(f"step_deg must be positive, got {step_deg}")
    n = span / step_deg
    if abs(n - round(n)) > 1e-9:
        raise ValueError(f"step_deg = {step_deg} does not divide {span:g} deg into whole steps")
    return int(round(n))
