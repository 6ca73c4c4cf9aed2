"""The room's geometry: a shoebox or a closed mesh as named walls, and pra's room of it.

:class:`RoomGeometry` holds what the walls are (names, areas, volume, the shoebox
dimensions or the mesh's polygons) and answers the geometric questions of
:class:`sim.room.HeadRoom`: distances to the walls, inside tests, the checks of a head
or source position against the walls, the bounding box. :func:`pra_room` builds
pyroomacoustics' room of the geometry with the walls' materials (the engine the facade
runs); mesh rooms come from :mod:`sim.room.mesh`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyroomacoustics as pra

from sim.limits import SHOEBOX_WALLS, short_of
from sim.room.mesh import load_room_mesh, mesh_polygons, mesh_wall_distance, polygon_area

__all__ = ["RoomGeometry", "check_rotation", "pra_room"]


@dataclass(frozen=True, eq=False)
class RoomGeometry:
    """The walls of a shoebox (corner at the origin) or of a closed mesh.

    Attributes
    ----------
    wall_names : list of str
        ``SHOEBOX_WALLS`` for a shoebox, ``wall0``, ``wall1``, ... for a mesh.
    volume : float
        Room volume, m^3.
    wall_areas : dict
        Wall name -> area, m^2.
    dimensions : ndarray, shape (3,), or None
        Shoebox size (Lx, Ly, Lz) in metres; None for a mesh room.
    mesh : trimesh.Trimesh or None
        The room surface of a mesh room.
    polygons : list of ndarray (K, 3), or None
        The mesh's coplanar triangles merged into polygon walls, m.
    triangles : ndarray, shape (T, 3, 3), or None
        The mesh's triangles, m (for wall distances).
    """

    wall_names: list
    volume: float
    wall_areas: dict
    dimensions: np.ndarray | None = None
    mesh: object = None
    polygons: list | None = None
    triangles: np.ndarray | None = None

    @classmethod
    def shoebox(cls, dimensions) -> "RoomGeometry":
        """A shoebox of three positive lengths in metres (a ValueError otherwise)."""
        d = np.asarray(dimensions, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.any(d <= 0):
            raise ValueError(f"dimensions must be three positive lengths in m, got {dimensions!r}")
        lx, ly, lz = d
        areas = {"west": ly * lz, "east": ly * lz, "south": lx * lz,
                 "north": lx * lz, "floor": lx * ly, "ceiling": lx * ly}
        return cls(list(SHOEBOX_WALLS), float(lx * ly * lz), areas, dimensions=d)

    @classmethod
    def from_mesh(cls, mesh) -> "RoomGeometry":
        """A closed mesh (trimesh or path, :func:`sim.room.mesh.load_room_mesh`)."""
        mesh = load_room_mesh(mesh)
        polys = mesh_polygons(mesh)
        names = [f"wall{i}" for i in range(len(polys))]
        areas = {n: polygon_area(p) for n, p in zip(names, polys)}
        return cls(names, float(mesh.volume), areas, mesh=mesh, polygons=polys,
                   triangles=mesh.triangles.copy())

    @property
    def is_shoebox(self) -> bool:
        """True for a shoebox, False for a mesh room."""
        return self.mesh is None

    def bbox_dims(self) -> np.ndarray:
        """Size of the bounding box (3,), m (the shoebox itself)."""
        if self.is_shoebox:
            return self.dimensions
        lo, hi = self.mesh.bounds
        return hi - lo

    def wall_distance(self, p) -> float:
        """Distance of the point ``p`` (3,) to the nearest wall, m."""
        if self.is_shoebox:
            return float(min(np.min(p), np.min(self.dimensions - p)))
        return mesh_wall_distance(self.triangles, p)

    def inside(self, p) -> bool:
        """True if ``p`` (3,) lies strictly inside the room (pra's test for a mesh)."""
        if self.is_shoebox:
            return bool(np.all(p > 0) and np.all(p < self.dimensions))
        room = pra.Room([_wall(name, poly, [0.0], [0.0])
                         for name, poly in zip(self.wall_names, self.polygons)])
        return bool(room.is_inside(p, include_borders=False))

    def describe(self) -> str:
        """The room in a few words, for error messages."""
        if self.is_shoebox:
            lx, ly, lz = self.dimensions
            return f"the {lx:g} x {ly:g} x {lz:g} m shoebox"
        return "the room mesh"

    def check_point(self, p, name: str, clearance: float) -> np.ndarray:
        """``p`` as a (3,) array if it is inside and ``clearance`` m from every wall.

        Raises ValueError naming ``name``, the point and the room otherwise."""
        p = np.asarray(p, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"{name} must be a 3-vector in metres, got {p!r}")
        where = self.describe()
        if not self.inside(p):
            raise ValueError(f"{name} {p.tolist()} is outside {where}")
        dw = self.wall_distance(p)
        if short_of(dw, clearance):
            raise ValueError(f"{name} {p.tolist()} is {dw:.3f} m from a wall of {where}; "
                             f"it needs at least {clearance:.3f} m")
        return p


def _wall(name, poly, absorption, scattering):
    """pra's wall of a polygon (K, 3) (pra wants (3, K) float32 corners)."""
    return pra.wall_factory(np.ascontiguousarray(poly.T, dtype=np.float32),
                            absorption, scattering, name)


def pra_room(geometry: RoomGeometry, materials: dict, **kwargs) -> pra.Room:
    """pyroomacoustics' room of ``geometry`` with ``materials`` (wall name ->
    ``pra.Material``); ``kwargs`` go to ``pra.ShoeBox`` / ``pra.Room`` (fs, max_order,
    air_absorption, ray_tracing, use_rand_ism)."""
    if geometry.is_shoebox:
        return pra.ShoeBox(geometry.dimensions, materials=dict(materials), **kwargs)
    walls = [_wall(name, poly, materials[name].absorption_coeffs,
                   materials[name].scattering_coeffs)
             for name, poly in zip(geometry.wall_names, geometry.polygons)]
    return pra.Room(walls, **kwargs)


def check_rotation(rotation, name: str) -> np.ndarray:
    """``rotation`` as a (3, 3) rotation matrix (orthonormal, det +1), or a ValueError
    naming ``name``."""
    R = np.asarray(rotation, dtype=float)
    if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6) \
            or np.linalg.det(R) <= 0:
        raise ValueError(f"{name} must be a 3x3 rotation matrix (orthonormal, det +1)")
    return R
