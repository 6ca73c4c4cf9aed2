"""One boundary-element solve of a head mesh, by reciprocity (bempp-cl).

The physics
-----------
A rigid (sound-hard) head in free field; bempp's time convention ``exp(-i w t)``
(outgoing waves ``exp(+i k r)``); the result is conjugated into the study's DTFT
convention (:mod:`sim.head.base`) at the very end, by :func:`field_from_densities`.

For an incident field ``u_inc`` the total surface pressure ``u`` solves the
Burton-Miller equation (P1 Galerkin, coupling ``eta = i / k``)::

    (1/2 I - K) u + eta W u = u_inc + eta du_inc/dn

(``K`` the double-layer and ``W`` bempp's hypersingular operator, ``-d/dn`` of the
double-layer potential, normals pointing out of the head); it has a unique solution at
every frequency, also at the interior resonances where ``(1/2 I - K)`` alone fails.
Discretised, ``A u = b(u_inc)`` with ``b_j = <phi_j, u_inc + eta du_inc/dn>``.

Reciprocity: the pressure at microphone ``m`` is ``c_m^T u`` (``c_m``: the P1
interpolation weights at the microphone's point on the mesh), so with the *adjoint*
density ``z_m = A^{-T} c_m``, one solve per microphone, ::

    p_m(u_inc) = z_m^T b(u_inc) = integral over the surface of
                 zeta_m(x) (u_inc(x) + eta du_inc/dn(x)) dS,

``zeta_m`` the P1 function with coefficients ``z_m``. For ``u_inc`` a point source at
``y`` this is ``S zeta_m (y) + eta D zeta_m (y)``: the field at ``y`` of a source at the
microphone, evaluated by the single- and double-layer potentials. Any set of
directions (plane waves: the far-field potentials) or distances then costs one
surface integral, :func:`field_from_densities`, computed here by a degree-4 rule on
each triangle (checked against bempp's potential operators in the tests).

Backend: bempp-cl's OpenCL kernels through pyopencl and pocl where they are
installed (``pip install headroom[bem]``), else its numba kernels;
:func:`backend` says which runs.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FORMULATION", "backend", "bytes_needed", "solve_densities",
           "field_from_densities", "QUAD_BARY", "QUAD_WEIGHTS"]

#: What the solver computes (enters the cache key).
FORMULATION = "burton-miller P1 galerkin, eta=i/k, adjoint densities, v1"

#: Dunavant's degree-4 rule on a triangle: barycentric points (6, 3) and weights
#: (summing to 1, times the triangle's area).
QUAD_BARY = np.array([
    [0.445948490915965, 0.445948490915965, 0.108103018168070],
    [0.445948490915965, 0.108103018168070, 0.445948490915965],
    [0.108103018168070, 0.445948490915965, 0.445948490915965],
    [0.091576213509771, 0.091576213509771, 0.816847572980459],
    [0.091576213509771, 0.816847572980459, 0.091576213509771],
    [0.816847572980459, 0.091576213509771, 0.091576213509771],
])
QUAD_WEIGHTS = np.array([0.223381589678011] * 3 + [0.109951743655322] * 3)

#: Dense complex matrices alive at once in a solve (bempp's K and W, their sum, the
#: LU factors overwrite the sum), each ``16 V^2`` bytes for ``V`` vertices.
_DENSE_MATRICES = 3


def backend() -> str:
    """The bempp-cl device interface that runs: ``"opencl"`` or ``"numba"``.

    Raises ValueError (one line) where bempp-cl is not installed."""
    try:
        import bempp_cl.api as bempp
    except ImportError:
        raise ValueError("the BEM head needs bempp-cl: pip install 'headroom[bem]' "
                         "(bempp-cl, numba; pyopencl and pocl-binary-distribution for "
                         "OpenCL)") from None
    return str(bempp.DEFAULT_DEVICE_INTERFACE)


def bytes_needed(n_vertices: int) -> int:
    """Peak memory of one solve of a mesh with ``n_vertices`` vertices, bytes (the dense
    matrices; the surface integral works in chunks of at most ~100 MB)."""
    return int(_DENSE_MATRICES * 16 * n_vertices ** 2 + 100e6)


def _vertex_to_dof(grid, space) -> np.ndarray:
    v2d = np.empty(grid.vertices.shape[1], dtype=np.int64)
    v2d[np.asarray(grid.elements).T.ravel()] = np.asarray(space.local2global).ravel()
    return v2d


def solve_densities(vertices, faces, mic_triangle, mic_bary, freq_hz: float,
                    c: float) -> np.ndarray:
    """The adjoint densities of every microphone at one frequency.

    Parameters
    ----------
    vertices : ndarray, shape (V, 3)
        Mesh vertices, m (outward-oriented, closed; :func:`sim.head.mesh_geometry.check_mesh`).
    faces : ndarray of int, shape (T, 3)
    mic_triangle : ndarray of int, shape (N,)
        The triangle holding each microphone.
    mic_bary : ndarray, shape (N, 3)
        The microphone's barycentric coordinates in it.
    freq_hz : float
        Frequency, Hz (> 0).
    c : float
        Speed of sound, m/s.

    Returns
    -------
    ndarray, complex, shape (V, N)
        ``z_m`` of every microphone, by vertex (bempp's convention, ``exp(-i w t)``).
    """
    import scipy.linalg as sla

    backend()
    import bempp_cl.api as bempp
    from bempp_cl.api.operators.boundary import helmholtz, sparse

    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    grid = bempp.Grid(np.ascontiguousarray(vertices.T),
                      np.ascontiguousarray(faces.T.astype(np.uint32)))
    space = bempp.function_space(grid, "P", 1)
    v2d = _vertex_to_dof(grid, space)
    n_dofs = space.global_dof_count
    k = 2 * np.pi * float(freq_hz) / float(c)
    eta = 1j / k
    a = np.asarray(helmholtz.double_layer(space, space, space, k).weak_form().to_dense())
    a *= -1.0
    a += np.asarray(sparse.identity(space, space, space).weak_form().to_dense()) * 0.5
    w = np.asarray(helmholtz.hypersingular(space, space, space, k).weak_form().to_dense())
    a += eta * w
    del w
    cmat = np.zeros((n_dofs, len(mic_triangle)), dtype=complex)
    for j, (t, bary) in enumerate(zip(mic_triangle, mic_bary)):
        for i in range(3):
            cmat[v2d[faces[t, i]], j] += bary[i]
    lu = sla.lu_factor(a, overwrite_a=True, check_finite=False)
    z = sla.lu_solve(lu, cmat, trans=1, check_finite=False)
    return z[v2d]                                    # by vertex


def field_from_densities(vertices, faces, densities, freq_hz: float, c: float,
                         directions_xyz, distance=None) -> np.ndarray:
    """The pressure at every microphone from sources in the given directions.

    Parameters
    ----------
    vertices, faces
        The mesh the densities were solved on.
    densities : ndarray, complex, shape (V, N)
        :func:`solve_densities`.
    freq_hz, c
        Frequency (Hz, > 0) and speed of sound (m/s).
    directions_xyz : ndarray, shape (M, 3)
        Unit vectors from the head centre (the mesh origin) towards the sources.
    distance : ndarray, shape (M,), optional
        Source distances, m; ``inf`` (or ``None`` for all): plane waves.

    Returns
    -------
    ndarray, complex, shape (M, N)
        Pressure over the free-field pressure at the origin, the study's convention
        (``exp(+i w t)``: conjugated from bempp's).
    """
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces)
    tri = vertices[faces]                                       # (T, 3, 3)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    cross = np.cross(e1, e2)
    area2 = np.linalg.norm(cross, axis=1)
    normals = cross / area2[:, None]
    xq = np.einsum("qi,tid->tqd", QUAD_BARY, tri).reshape(-1, 3)        # (T*6, 3)
    nq = np.repeat(normals, len(QUAD_WEIGHTS), axis=0)
    wq = (0.5 * area2[:, None] * QUAD_WEIGHTS[None, :]).reshape(-1)
    zq = np.einsum("qi,tin->tqn", QUAD_BARY, densities[faces]).reshape(-1, densities.shape[1])
    wz = wq[:, None] * zq                                        # (Q, N)
    k = 2 * np.pi * float(freq_hz) / float(c)
    d = np.asarray(directions_xyz, dtype=float)
    r = np.full(len(d), np.inf) if distance is None else np.asarray(distance, float)
    out = np.empty((len(d), densities.shape[1]), dtype=complex)
    chunk = max(1, int(4e6 // len(xq)))
    for s in range(0, len(d), chunk):
        dd, rr = d[s:s + chunk], r[s:s + chunk]
        plane = np.isinf(rr)
        kern = np.empty((len(dd), len(xq)), dtype=complex)
        if plane.any():
            # u_inc = exp(-i k d.x), eta du/dn = (i/k)(-i k d.n) u = (d.n) u
            dp = dd[plane]
            kern[plane] = np.exp(-1j * k * (dp @ xq.T)) * (1.0 + dp @ nq.T)
        if (~plane).any():
            y = dd[~plane] * rr[~plane, None]                       # (M', 3)
            diff = xq[None, :, :] - y[:, None, :]                   # (M', Q, 3)
            dist = np.linalg.norm(diff, axis=2)
            u = (rr[~plane, None] / dist) * np.exp(1j * k * (dist - rr[~plane, None]))
            dudn = u * (1j * k - 1.0 / dist) * np.einsum("mqd,qd->mq", diff, nq) / dist
            kern[~plane] = u + (1j / k) * dudn
        out[s:s + chunk] = kern @ wz
    return np.conj(out)
