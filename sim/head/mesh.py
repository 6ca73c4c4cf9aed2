"""A head of any shape: transfer functions from a closed surface mesh by the BEM.

:class:`MeshHead` follows the :class:`~sim.head.base.HeadModel` protocol. The solver
(Burton-Miller, P1, reciprocity: one solve per microphone and frequency, then a
surface integral for any set of directions or distances) is :mod:`sim.head.bem_solve`;
the mesh checks and the microphones' projection are :mod:`sim.head.mesh_geometry`.

Bands: a frequency ``f`` is solved on the mesh subdivided ``b`` times (trimesh's
midpoint subdivision; ``b`` the smallest with ``c / (f h_b) >= 6``, ``h_b`` the longest
edge after ``b`` subdivisions), so every band has at least :data:`ELEMENTS_PER_WAVELENGTH`
elements per wavelength at its top. Subdivision keeps the surface (flat facets stay
flat): it refines the solution, not the geometry.

Cache: each (band, frequency) solution -- the microphones' adjoint densities on the
band's mesh -- is one entry of :class:`sim.cache.Cache` (kind ``bem_surface``), keyed by
the SHA-256 of the mesh, the microphones' projected positions, the band, the
frequency, the speed of sound and the solver's source; a later call (or the CLI after an
interrupt) takes it from there.

Measured (tests/test_mesh_head.py, this 2-core machine): a 1280-face icosphere of the
default head's radius (58.2 mm) and microphones against :class:`RigidSphereHead`,
200 directions, error energy over reference energy -63, -57, -52, -45 dB at 250, 500,
1000, 2000 Hz.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.checks import check_freqs
from sim.geometry import SPEED_OF_SOUND, Directions
from sim.head.base import check_distance
from sim.head.bem_solve import FORMULATION, bytes_needed, field_from_densities, solve_densities
from sim.head.freq_interp import grid_nodes, interpolate, stencil
from sim.head.mesh_geometry import (
    MAX_MIC_DISPLACEMENT_M,
    check_mesh,
    load_mesh,
    max_edge_m,
    mesh_digest,
    project_mics,
)

__all__ = ["ELEMENTS_PER_WAVELENGTH", "DEFAULT_MAX_MEMORY", "DEFAULT_FREQ_GRID_HZ",
           "DEFAULT_INTERP_ORDER", "MeshHead"]

#: Elements per wavelength at the top of every band (the usual BEM rule, on the
#: longest edge).
ELEMENTS_PER_WAVELENGTH = 6.0
#: Memory one solve may take, bytes (the issue's bound: 4 GB);
#: ``HEADROOM_BEM_MEMORY`` (bytes, or with K/M/G) overrides it.
DEFAULT_MAX_MEMORY = 4 * 1024 ** 3
#: The solved frequencies (:func:`sim.head.freq_interp.grid_nodes`): every 125 Hz up to
#: 1 kHz, every 250 Hz above; and the Lagrange stencil between them. Measured by
#: ``tools/bem_interpolation.py`` (``reports/head/bem_interpolation.csv``, error energy
#: against direct solves between the nodes, 200 directions, 12 EARS microphones): on the
#: 1280-triangle sphere, 6 points every 250 Hz give -65 dB for plane waves (4 points
#: -56 dB); every 125 Hz -98 dB; a source at 1.1 m needs the 125 Hz step at the low end,
#: where its near field varies (-68 dB; 250 Hz there: -27 dB).
DEFAULT_FREQ_GRID_HZ = (125.0, 1000.0, 250.0)
DEFAULT_INTERP_ORDER = 6
#: Cache kind of a band's surface solution at one frequency.
CACHE_KIND = "bem_surface"


def _max_memory(value) -> int:
    if value is not None:
        return int(value)
    env = os.environ.get("HEADROOM_BEM_MEMORY")
    if env:
        from sim.cache import parse_size

        return parse_size(env, "HEADROOM_BEM_MEMORY")
    return DEFAULT_MAX_MEMORY


@dataclass(frozen=True, eq=False)
class MeshHead:
    """Microphones on a rigid head of any shape (BEM, :mod:`sim.head.bem_solve`).

    Parameters
    ----------
    mesh : str, Path or trimesh.Trimesh
        A closed, consistently oriented surface in metres (STL, OBJ, PLY, ...), in the
        head frame: origin at the head centre (the transfer is normalised to the
        free-field pressure there), +y the face's direction, +z up.
    mic_positions_m : array_like, shape (N, 3)
        Microphone positions, m; each is projected onto the surface (nearest point),
        and one farther than ``max_mic_displacement_m`` is refused.
    source_distance : float, optional
        Default source distance from the head centre, m (outside the mesh's bounding
        sphere); ``None`` (or ``inf``): plane waves.
    c : float
        Speed of sound, m/s.
    cache : sim.cache.Cache, optional
        Where the band solutions are kept (default: ``Cache()``, ``$HEADROOM_CACHE``).
    max_memory_bytes : int, optional
        Memory one solve may take (default :data:`DEFAULT_MAX_MEMORY`).
    executor : sim.evaluate.executor.Executor, optional
        Solves the missing frequencies in parallel (local processes or Dask); ``None``:
        in this process.
    progress : callable, optional
        ``progress(done, total)`` after each solved frequency.
    name : str
        For :meth:`describe` (default: the file name).
    freq_grid_hz : (float, float, float) or None
        ``(step, change, coarse_step)``: solve every ``step`` Hz up to ``change`` and
        every ``coarse_step`` Hz above, and interpolate between
        (:mod:`sim.head.freq_interp`; default :data:`DEFAULT_FREQ_GRID_HZ`); ``None``:
        solve at every requested frequency.
    interp_order : int
        Points of the interpolation stencil (even; default :data:`DEFAULT_INTERP_ORDER`).

    Attributes
    ----------
    mic_positions_m : ndarray, shape (N, 3)
        The projected positions on the surface, m.
    mics : MicsOnMesh
        Given and projected positions and each displacement (``mics.report()``).
    radius : float
        The mesh's bounding radius about the head centre, m (room clearances).
    """

    mesh: object
    mic_positions_m: np.ndarray
    source_distance: float | None = None
    c: float = SPEED_OF_SOUND
    cache: object = field(default=None, repr=False)
    max_memory_bytes: int | None = field(default=None, repr=False)
    executor: object = field(default=None, repr=False)
    progress: object = field(default=None, repr=False)
    name: str = ""
    max_mic_displacement_m: float = field(default=MAX_MIC_DISPLACEMENT_M, repr=False)
    freq_grid_hz: tuple | None = DEFAULT_FREQ_GRID_HZ
    interp_order: int = DEFAULT_INTERP_ORDER

    def __post_init__(self):
        if self.freq_grid_hz is not None:
            try:
                step, change, coarse = (float(x) for x in self.freq_grid_hz)
            except (TypeError, ValueError):
                raise ValueError(f"freq_grid_hz must be (step, change, coarse_step) in Hz "
                                 f"or None, got {self.freq_grid_hz!r}") from None
            ok = all(math.isfinite(x) and 1.0 <= x <= 2000.0 for x in (step, coarse)) \
                and math.isfinite(change) and 0 < change <= 24000 \
                and abs(change / step - round(change / step)) < 1e-9
            if not ok:
                raise ValueError(f"freq_grid_hz {self.freq_grid_hz!r}: steps must lie in "
                                 "[1, 2000] Hz and change (<= 24 kHz) be a multiple of step")
            object.__setattr__(self, "freq_grid_hz", (step, change, coarse))
        if int(self.interp_order) != self.interp_order or self.interp_order < 2 \
                or self.interp_order % 2 or self.interp_order > 12:
            raise ValueError(f"interp_order must be an even integer in [2, 12], got "
                             f"{self.interp_order!r}")
        what = (f"mesh {self.mesh}" if isinstance(self.mesh, (str, Path)) else "mesh")
        m = check_mesh(load_mesh(self.mesh, "mesh"), what)
        object.__setattr__(self, "vertices", np.asarray(m.vertices, float))
        object.__setattr__(self, "faces", np.asarray(m.faces, np.int64))
        self.vertices.setflags(write=False), self.faces.setflags(write=False)
        if not self.name:
            object.__setattr__(self, "name", Path(self.mesh).name
                               if isinstance(self.mesh, (str, Path)) else "trimesh")
        c = float(self.c)
        if not math.isfinite(c) or c <= 0:
            raise ValueError(f"speed of sound c must be finite and > 0, got {self.c!r}")
        object.__setattr__(self, "c", c)
        mics = project_mics(m, self.mic_positions_m,
                            max_displacement_m=self.max_mic_displacement_m)
        object.__setattr__(self, "mics", mics)
        object.__setattr__(self, "mic_positions_m", mics.positions_m)
        radius = float(np.max(np.linalg.norm(self.vertices, axis=1)))
        object.__setattr__(self, "radius", radius)
        if self.source_distance is not None and np.isposinf(self.source_distance):
            object.__setattr__(self, "source_distance", None)
        if self.source_distance is not None:
            d = check_distance(self.source_distance, 1, minimum=radius)
            object.__setattr__(self, "source_distance", float(d[0]))
        object.__setattr__(self, "max_memory_bytes", _max_memory(self.max_memory_bytes))
        object.__setattr__(self, "_digest", mesh_digest(self.vertices, self.faces))
        object.__setattr__(self, "_bands", {0: (self.vertices, self.faces)})
        object.__setattr__(self, "_memo", {})
        object.__setattr__(self, "edge_m", max_edge_m(self.vertices, self.faces))

    # -- what it is ---------------------------------------------------------------
    @property
    def n_mics(self) -> int:
        """Number of microphones N."""
        return len(self.mic_positions_m)

    def describe(self) -> str:
        """One line for reports: mesh, size, microphones and displacement, distance."""
        src = ("plane waves" if self.source_distance is None
               else f"designed for a source at {self.source_distance:g} m")
        g = self.freq_grid_hz
        grid = ("solved at every frequency" if g is None else
                f"solved every {g[0]:g} Hz to {g[1]:g} Hz and every {g[2]:g} Hz above, "
                f"{self.interp_order}-point interpolation between")
        return (f"BEM mesh head ({self.name}, {len(self.faces)} triangles, longest edge "
                f"{1e3 * self.edge_m:.1f} mm, bounding radius {1e3 * self.radius:.1f} mm), "
                f"{self.n_mics} microphones projected onto it (at most "
                f"{1e3 * self.mics.displacement_m.max():.2f} mm), {src}, {grid}")

    def content_fingerprint(self) -> str:
        """SHA-256 of what the transfer depends on (for :func:`sim.cache.head_fingerprint`,
        which would otherwise probe the transfer at 7.9 kHz: a BEM solve)."""
        from sim.cache import key_of

        return key_of("mesh_head", {"mesh": self._digest, "mics": self.mic_positions_m,
                                    "c": self.c, "source_distance": self.source_distance,
                                    "formulation": FORMULATION,
                                    "freq_grid_hz": self.freq_grid_hz,
                                    "interp_order": self.interp_order})

    # -- bands --------------------------------------------------------------------
    def band_of(self, freq_hz: float) -> int:
        """Subdivisions needed for :data:`ELEMENTS_PER_WAVELENGTH` at ``freq_hz``."""
        if freq_hz <= 0:
            return 0
        need = ELEMENTS_PER_WAVELENGTH * self.edge_m * freq_hz / self.c   # > 1: too coarse
        # a band's own top (need = 2^b up to rounding) stays in that band
        return max(0, math.ceil(math.log2(need) - 1e-9)) if need > 1 + 1e-9 else 0

    def band_top_hz(self, band: int) -> float:
        """Highest frequency of a band, Hz."""
        return self.c / (ELEMENTS_PER_WAVELENGTH * self.edge_m / 2 ** band)

    def band_size(self, band: int) -> tuple[int, int]:
        """(vertices, triangles) of a band's mesh, without building it: midpoint
        subdivision adds one vertex per edge (``3 T / 2`` on a closed mesh) and makes
        four triangles of each."""
        v, t = len(self.vertices), len(self.faces)
        for _ in range(band):
            v, t = v + 3 * t // 2, 4 * t
        return v, t

    def band_mesh(self, band: int):
        """(vertices, faces) of a band's mesh."""
        if band not in self._bands:
            import trimesh

            v, f = self.band_mesh(band - 1)
            m = trimesh.Trimesh(v, f, process=False).subdivide()
            self._bands[band] = (np.asarray(m.vertices, float), np.asarray(m.faces, np.int64))
        return self._bands[band]

    def check_fmax(self, fmax_hz: float, what: str = "fmax") -> None:
        """Refuse (ValueError, one line) a top frequency whose band's dense solve would
        take more than ``max_memory_bytes``; estimated before any work."""
        band = self.band_of(float(fmax_hz))
        n_vert = self.band_size(band)[0]
        need = bytes_needed(n_vert)
        if need > self.max_memory_bytes:
            fit = max((b for b in range(band) if bytes_needed(self.band_size(b)[0])
                       <= self.max_memory_bytes), default=None)
            top = f"{self.band_top_hz(fit):.0f} Hz" if fit is not None else "no frequency"
            raise ValueError(
                f"{what} {fmax_hz:g} Hz needs the mesh {self.name} subdivided {band} times "
                f"({n_vert} vertices, about {need / 1e9:.1f} GB for the dense BEM solve, "
                f"more than the {self.max_memory_bytes / 1e9:.1f} GB allowed); lower "
                f"{what} to {top} or set HEADROOM_BEM_MEMORY")

    # -- solutions ----------------------------------------------------------------
    def _key(self, band: int, freq_hz: float) -> dict:
        from sim.cache import code_fingerprint

        return {"mesh": self._digest, "mics_tri": self.mics.triangle,
                "mics_bary": self.mics.bary, "band": band, "freq_hz": float(freq_hz),
                "c": self.c, "formulation": FORMULATION,
                "code": code_fingerprint("sim.head.bem_solve")}

    def _cache(self):
        if self.cache is None:
            from sim.cache import Cache

            object.__setattr__(self, "cache", Cache())
        return self.cache

    def _band_mics(self, band: int):
        """Each microphone's triangle and barycentric coordinates on a band's mesh (the
        projected point lies on the subdivided surface too: the same facets)."""
        if band == 0:
            return self.mics.triangle, self.mics.bary
        from sim.head.mesh_geometry import closest_points

        v, f = self.band_mesh(band)
        _, _, tri, bary = closest_points(v[f], self.mic_positions_m)
        return tri, bary

    def densities(self, freq_hz: float) -> tuple[int, np.ndarray]:
        """(band, adjoint densities (V_b, N)) at one frequency, from the cache or solved."""
        band = self.band_of(freq_hz)
        cache = self._cache()
        if not cache.enabled and freq_hz in self._memo:   # no cache: kept in memory
            return band, self._memo[freq_hz]
        hit = cache.load(CACHE_KIND, self._key(band, freq_hz))
        if hit is not None:
            return band, hit["z"]
        v, f = self.band_mesh(band)
        tri, bary = self._band_mics(band)
        z = solve_densities(v, f, tri, bary, freq_hz, self.c)
        if cache.enabled:
            cache.store(CACHE_KIND, self._key(band, freq_hz), {"z": z})
        else:
            self._memo[freq_hz] = z
        return band, z

    def _solved(self, freq_hz: float) -> bool:
        cache = self._cache()
        if not cache.enabled:
            return freq_hz in self._memo
        from sim.cache import key_of

        key = key_of(CACHE_KIND, self._key(self.band_of(freq_hz), freq_hz))
        return cache.path_for(CACHE_KIND, key).is_file()

    def grid_freqs(self, freqs_hz, plane: bool | None = None) -> np.ndarray:
        """The solved frequencies that :meth:`transfer` at ``freqs_hz`` needs, Hz
        (positive, sorted): the nodes of its stencils, for plane waves (``plane``
        True), point sources (False) or both (None), or ``freqs_hz`` itself without a
        grid."""
        f = check_freqs(freqs_hz)
        if self.freq_grid_hz is None:
            return np.unique(f[f > 0])
        nodes = self._nodes(f)
        ks = []
        for lim in ((True, False) if plane is None else (bool(plane),)):
            index, weight = stencil(f, nodes, self.interp_order, lim)
            ks.append(np.abs(index[weight != 0]))      # on a node: itself only
        k = np.unique(np.concatenate(ks))
        return nodes[k[k > 0] - 1]

    def _nodes(self, f) -> np.ndarray:
        return grid_nodes(float(np.max(f)) if np.size(f) else 0.0, self.freq_grid_hz,
                          self.interp_order)

    def solve(self, freqs_hz, plane: bool | None = None) -> int:
        """Solve (or find in the cache) what :meth:`transfer` at ``freqs_hz`` needs
        (:meth:`grid_freqs`, ``plane`` as there); returns how many were solved. Uses
        :attr:`executor` where given, and reports :attr:`progress`."""
        f = self.grid_freqs(freqs_hz, plane)
        if f.size:
            self.check_fmax(float(f.max()))
        cache = self._cache()
        todo = [float(x) for x in f if not self._solved(float(x))]
        done = f.size - len(todo)
        if self.progress is not None:
            self.progress(done, f.size)
        # workers hand their solutions over through the cache: without one, solve here;
        # and here too where forked workers would inherit this process's OpenCL
        parallel = self.executor is not None and len(todo) > 1 and cache.enabled
        forks = parallel and not self.executor.distributed and self.executor.workers > 1
        if forks and not fork_safe():
            warnings.warn("this process has already solved with bempp's OpenCL, which a "
                          f"forked worker cannot use: the {len(todo)} frequencies are "
                          "solved here, one after the other (solve in a fresh process, "
                          "or on a Dask scheduler, to spread them)", RuntimeWarning,
                          stacklevel=2)
            parallel = False
        if parallel:
            import dataclasses

            # the workers get a plain copy (no executor, no progress bar), built from the
            # positions as given so that it projects them identically
            plain = dataclasses.replace(self, mic_positions_m=self.mics.given_m,
                                        executor=None, progress=None)
            for outcome in self.executor.map(_solve_item, plain, todo):
                if outcome.error is not None:
                    raise outcome.error
                done += 1
                if self.progress is not None:
                    self.progress(done, f.size)
        else:
            for x in todo:
                self.densities(x)
                done += 1
                if self.progress is not None:
                    self.progress(done, f.size)
        return len(todo)

    # -- the HeadModel contract -----------------------------------------------------
    def transfer(self, freqs_hz, directions: Directions, distance=None) -> np.ndarray:
        """Complex transfer functions at the microphones, shape (F, M, N).

        Parameters
        ----------
        freqs_hz : array_like, shape (F,)
            Frequencies in Hz, >= 0. With :attr:`freq_grid_hz` (the default) each is
            interpolated between the solved nodes around it (exact on them); 0
            gives the static limit of plane waves, exactly 1 (for a point source,
            whose static field is not uniform, the real part of the grid's extrapolation
            to 0).
        directions : Directions
            M directions of arrival (from the head centre towards the source).
        distance : float or array_like of shape (M,), optional
            Source distance(s) from the head centre, m, each outside the bounding
            sphere; ``np.inf`` (also per entry): a plane wave. ``None``:
            ``self.source_distance`` (``None`` there: plane waves).

        Returns
        -------
        ndarray, complex, shape (F, M, N)
            Pressure over the free-field pressure at the head centre, head absent.
        """
        f = check_freqs(freqs_hz)
        if not isinstance(directions, Directions):
            raise ValueError("directions must be a sim.geometry.Directions")
        if distance is None:
            distance = self.source_distance
        r = None
        if distance is not None:
            d = np.broadcast_to(np.asarray(distance, dtype=float), (directions.n,))
            plane = np.isposinf(d)
            checked = check_distance(np.where(plane, 2 * self.radius + 1.0, d),
                                     directions.n, minimum=self.radius)
            r = np.where(plane, np.inf, checked)
        plane = r is None or bool(np.all(np.isinf(r)))
        self.solve(f, plane)
        if self.freq_grid_hz is not None:
            return interpolate(f, self._nodes(f), self.interp_order,
                               lambda fk: self._field(fk, directions, r),
                               (directions.n, self.n_mics), static_limit=plane)
        out = np.ones((f.size, directions.n, self.n_mics), dtype=complex)
        for i, x in enumerate(f):
            if x <= 0:
                continue                        # static limit: uniform pressure, exactly 1
            out[i] = self._field(float(x), directions, r)
        return out

    def _field(self, freq_hz: float, directions: Directions, r) -> np.ndarray:
        """The transfer (M, N) at one solved frequency (> 0), by the surface integral."""
        band, z = self.densities(float(freq_hz))
        v, fc = self.band_mesh(band)
        return field_from_densities(v, fc, z, float(freq_hz), self.c, directions.vectors, r)


def fork_safe() -> bool:
    """Whether a process forked from this one can still solve: False once this process
    has made bempp-cl's OpenCL context (pocl's threads do not survive a fork: measured,
    two forked workers then sat at 0 % CPU for minutes on a solve that takes seconds).
    The numba backend, and a process that has not solved yet, are safe. (Here, not in
    :mod:`sim.head.bem_solve`: that module's source text keys the cached solves.)"""
    import sys

    kernels = sys.modules.get("bempp_cl.core.opencl_kernels")
    # bempp keeps its context in a module global, made on the first OpenCL assembly
    return kernels is None or (getattr(kernels, "_DEFAULT_CPU_CONTEXT", None) is None
                               and getattr(kernels, "_DEFAULT_GPU_CONTEXT", None) is None)


def _solve_item(head: MeshHead, freq_hz: float) -> None:
    """Executor task: solve one frequency into the cache (nothing returned: the parent
    reads the cache)."""
    head.densities(freq_hz)
