"""Build the shipped head meshes (``sim/data/meshes/*.stl``) from trimesh primitives.

``python tools/make_meshes.py [--out sim/data/meshes]``. Needs trimesh and, for the
union of head, neck and torso, manifold3d (``pip install manifold3d``; Apache-2.0).
Deterministic: the same script writes the same files.

All in metres, head frame (origin at the head centre, +y the face's direction, +z up):

* ``sphere``: icosphere (3 subdivisions of the icosahedron: 1280 triangles, 642
  vertices), radius :data:`EARS_RADIUS_M` = 58.2 mm, the sphere fitted to the EARS
  head's 12 microphones (``layout: ears``): the validation case against the series.
* ``nao_like``: a rounded head of the NAO's size: an ellipsoid of half-width 61 mm (x),
  half-depth 59 mm (y) and half-height 56 mm (z), scaled from the coarsest geodesic
  sphere whose longest edge is at most :data:`MAX_EDGE_M` (720 triangles). The EARS microphones (``layout: ears``, on the 58.2 mm sphere about the
  fitted centre) project onto it within :data:`MAX_EARS_DISPLACEMENT_M`; the script
  checks that and prints each displacement.
* ``head_torso``: that head on a neck (an ellipsoid of radius 24 mm from z = -20 mm to
  z = -105 mm) and a torso (an ellipsoid of half-width 100 mm, half-depth 60 mm,
  half-height 90 mm centred 190 mm below the head centre), united (manifold3d); each
  part the coarsest geodesic ellipsoid with edges at most :data:`MAX_EDGE_M`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh

EARS_RADIUS_M = 0.0582
MAX_EARS_DISPLACEMENT_M = 0.005
HEAD_SEMI_AXES_M = (0.061, 0.059, 0.056)
NECK_RADIUS_M, NECK_TOP_M, NECK_BOTTOM_M = 0.024, -0.020, -0.105
TORSO_SEMI_AXES_M, TORSO_CENTRE_Z_M = (0.100, 0.060, 0.090), -0.190
#: Longest edge of the shipped shapes, m: one midpoint subdivision (sim.head.mesh's
#: band 1) then has 6 elements per wavelength up to 8.53 kHz, above the study's 8 kHz
#: and the interpolation stencil's top grid points (8.375 kHz), so the whole study
#: needs two bands; the icosphere's 1280 triangles (9.6-10 mm) need a 2562-vertex band 1
#: from 5.7 kHz, 2.5 times the solve time of these meshes (benchmarks/bem_cost.py).
MAX_EDGE_M = 0.0134


def sphere() -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=3, radius=EARS_RADIUS_M)


def geodesic_sphere(n: int) -> trimesh.Trimesh:
    """The unit sphere as a class-I geodesic polyhedron: each icosahedron face cut into
    ``n^2`` triangles, the points pushed onto the sphere (``20 n^2`` triangles; any
    ``n``, where the icosphere only has ``n`` a power of 2)."""
    ico = trimesh.creation.icosahedron()
    points, faces = [], []
    for a, b, c in ico.vertices[ico.faces]:
        index = {}
        for i in range(n + 1):
            for j in range(n + 1 - i):
                p = (i * a + j * b + (n - i - j) * c) / n
                index[i, j] = len(points)
                points.append(p / np.linalg.norm(p))
        for i in range(n):
            for j in range(n - i):
                faces.append([index[i, j], index[i + 1, j], index[i, j + 1]])
                if i + j < n - 1:
                    faces.append([index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]])
    m = trimesh.Trimesh(np.array(points), np.array(faces))      # merges the shared points
    m.fix_normals()
    return m


def ellipsoid(semi_axes, max_edge_m=MAX_EDGE_M) -> trimesh.Trimesh:
    """The coarsest geodesic ellipsoid whose longest edge is at most ``max_edge_m``."""
    from sim.head.mesh_geometry import max_edge_m as longest

    for n in range(2, 40):
        m = geodesic_sphere(n)
        m.apply_transform(np.diag([*semi_axes, 1.0]))
        if longest(m.vertices, m.faces) <= max_edge_m:
            return m
    raise ValueError(f"no geodesic ellipsoid {semi_axes} with edges <= {max_edge_m} m")


def nao_like() -> trimesh.Trimesh:
    return ellipsoid(HEAD_SEMI_AXES_M)


def head_torso() -> trimesh.Trimesh:
    head = nao_like()
    # an elongated ellipsoid, not trimesh's capsule: its cylinder is one band of long
    # triangles, which would set the longest edge (and so every band's refinement)
    half = 0.5 * (NECK_TOP_M - NECK_BOTTOM_M)
    neck = ellipsoid((NECK_RADIUS_M, NECK_RADIUS_M, half))
    neck.apply_translation([0, 0, 0.5 * (NECK_TOP_M + NECK_BOTTOM_M)])
    torso = ellipsoid(TORSO_SEMI_AXES_M)
    torso.apply_translation([0, 0, TORSO_CENTRE_Z_M])
    body = trimesh.boolean.union([head, neck, torso], engine="manifold")
    body.merge_vertices()
    return body


def ears_positions():
    """The EARS microphones on their fitted sphere (None where the data are absent)."""
    from sim.head.factory import EARS_POSITIONS, layout_head

    if not EARS_POSITIONS.is_file():
        return None
    return layout_head("ears").mic_positions_m


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("sim/data/meshes"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    from sim.head.mesh_geometry import check_mesh, max_edge_m, project_mics

    ears = ears_positions()
    for name, build in (("sphere", sphere), ("nao_like", nao_like), ("head_torso", head_torso)):
        m = check_mesh(build(), name)
        path = args.out / f"{name}.stl"
        m.export(path)
        ext = m.bounds
        print(f"{name}: {len(m.faces)} triangles, {len(m.vertices)} vertices, longest edge "
              f"{1e3 * max_edge_m(m.vertices, m.faces):.1f} mm, x {ext[0, 0]:.3f}..{ext[1, 0]:.3f}"
              f" y {ext[0, 1]:.3f}..{ext[1, 1]:.3f} z {ext[0, 2]:.3f}..{ext[1, 2]:.3f} m, "
              f"{path.stat().st_size / 1e3:.0f} kB -> {path}")
        if ears is not None:
            mics = project_mics(m, ears, max_displacement_m=MAX_EARS_DISPLACEMENT_M,
                                what=f"{name}: EARS microphones")
            print(f"  EARS microphones moved {1e3 * mics.displacement_m.min():.2f}.."
                  f"{1e3 * mics.displacement_m.max():.2f} mm onto it")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
