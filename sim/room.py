"""Head-related room impulse responses: image sources + a ray-traced diffuse tail.

:class:`HeadRoom` puts a head model (anything following :class:`sim.head.HeadModel`)
into a room simulated with pyroomacoustics (pra) and returns the (N, T) impulse
responses from a point source to the head's N microphones. pra itself only knows
omnidirectional (or simple directive) point microphones; here every acoustic arrival
reaches the microphones through the head's transfer function for its direction of
arrival in the head frame.

How an RIR is built
-------------------
1. **Early part (direct path + image sources).** pra's image source model is run for
   one receiver at the head centre (``Room.image_source_model()``); for each visible
   image k we take its position, order and per-octave-band wall attenuation
   ``damping`` (amplitude, product of ``sqrt(1 - alpha)`` over the walls hit). The
   arrival's short filter is built on a coarse FFT grid of ``n_fft_short`` points
   (256 at 16 kHz, i.e. 16 ms; scaled with fs)::

       H_k(f) = head.transfer(f, u_k, r_k) * G_k(f) * A_air,k(f) / (4 pi r_k)
                * exp(-j 2 pi f (frac_k + P) / fs) * W(f)

   * ``u_k`` the direction of arrival brought into the head frame by ``R.T``;
     ``r_k`` the image distance from the head centre. The head is evaluated at the
     arrival's own distance (``distance=r_k``), so an analytic sphere gets the near
     field of the 1 m direct path right; a measured head (SOFA) ignores the distance
     and uses its measurement distance (per the HeadModel protocol), which is exact
     only for arrivals at that distance (level and near-field differences elsewhere:
     the 1/(4 pi r) spreading is still applied exactly).
   * ``G_k(f)`` the wall attenuation: the band amplitudes interpolated smoothly with
     pra's own power-complementary Antoni octave filters, ``G(f) = sum_b d_b g_b(f)^2``
     (``sum_b g_b^2 = 1``), the frequency response that pra's
     ``octave_bands.synthesis`` produces. **Zero phase** (a real, positive gain).
   * the exact delay ``r_k / c`` is split into an integer part and a fraction; the
     fraction (plus a pre-delay ``P = n_fft_short // 4`` samples that holds the
     non-causal part of the head response, which leads the centre by up to
     radius / c, and of the interpolation filters) is a linear phase. The short IR
     ``irfft(H_k)`` is overlap-added at sample ``floor(r_k fs / c) - P``.
   * ``W(f)`` a raised-cosine roll-off from 0.9 * fs/2 to fs/2 (zero at Nyquist), so
     that the band-limited fractional delay has a compact impulse response and the
     coarse grid is exact: below 0.9 * fs/2 the RIR's spectrum equals the head
     transfer times ``exp(-j w r / c) / (4 pi r)`` (< -60 dB error in the tests).

2. **Late tail (hybrid mode).** pra's ray tracer is run for ONE omni receiver at the
   head centre (pra's ``receiver_radius``, default 0.5 m; the histogram is normalised
   by the hit probability, so the radius only affects the variance, not the energy).
   In hybrid mode pra logs only rays with more specular reflections than the ISM
   order (plus scattered energy), exactly as its own hybrid ``compute_rir``; we use
   its energy histogram per octave band ``rt_histograms[0][0][0]`` (B, bins) as is,
   so the switch-over follows pra. The histogram is in pra's units (ISM amplitude
   1/r), hence divided by (4 pi)^2 for our 1/(4 pi r) convention; it is the energy
   per histogram bin of an omni receiver at the head centre.

   The tail is synthesised frame by frame (STFT, frame ``n_fft_tail`` = 512 at
   16 kHz, hop a quarter of it, Hann windows whose squares sum to one): in frame k,
   bin f the microphone spectra are ``Y = sqrt(S_k(f)) L(f) Z`` with ``Z`` a vector
   of independent unit complex Gaussians, ``S_k(f) = sum_b g_b(f)^2 E_b(t_k)`` the
   histogram's per-band energy (linearly interpolated in time as pra does) spread over
   the band with the same octave filters, and ``L(f) L(f)^H = C(f)`` the head's
   diffuse-field cross-spectral matrix
   ``C(f) = (1/4pi) sum_m w_m H(f, u_m) H(f, u_m)^H`` over ``n_tail_directions``
   (1024) Fibonacci directions. This is *identical in distribution* to summing M
   independent Gaussian noises, one per direction, each filtered by the head
   (``sum_m H_m X_m`` with ``X_m ~ CN(0, s/M)`` is ``CN(0, s C)``), but costs N
   instead of M noise streams. So the tail has the coherence of a diffuse field on
   this head, and an omni at the head centre (H = 1) would get exactly the histogram
   energy. ``tail_method="directions"`` does the literal sum over directions (slower;
   for checks). The head is evaluated at ``tail_distance`` (the distance sound travels
   before the tail starts, >= 5 m: nearly plane waves).

Energy: an omni receiver at the head centre gets exactly the histogram energy (test).
pra's own ``compute_rt_rir`` gives about 1.3x (+1.2 dB) more tail energy than its
histogram once its Poisson rate saturates (10^4 /s at 16 kHz: impulses that fall on the
same sample are counted once in its local power normalisation but added twice), so
``omni_rir`` tails are that much louder than ours; decay rates agree (T30 within 1-2 %).

Determinism: pra's RNGs are seeded with ``pra.random.seed(seed)`` before its ISM / ray
tracing (pra's ray directions are a deterministic Fibonacci set; its RNG is only used
in inside-tests), and our tail noise uses ``np.random.default_rng`` seeded by
``(seed, source position in 0.1 mm)``, so the same seed and source give the same array
bit for bit, and two sources in one room get independent tails.

Source directivity
------------------
``rir(position, directivity=SourceDirectivity(pattern, facing))`` gives the source a
frequency-independent first-order pattern ``g(cos) = a + (1 - a) cos(angle from
facing)`` (:data:`DIRECTIVITY_PATTERNS`: a = 1 omni, 0.7 subcardioid, 0.5 cardioid,
0.25 hypercardioid), normalised so that the on-axis pressure equals the omni source's
(g = 1 on axis). Every image-source arrival is weighted by g of its emission direction
seen in the REAL source's frame: an image of a shoebox is the source mirrored by the
walls it reflected from, so its orientation is the source's with each axis flipped that
has an odd number of reflections (the parity follows from the image position,
``x_img = +x_s + 2 n Lx`` even, ``-x_s + 2 n Lx`` odd); the direction image -> head is
un-mirrored and g applied (the direct path: the direction source -> head). The
diffuse tail is an approximation: pra's ray tracer is run for an omni source, and the
diffuse energy is proportional to the radiated power, so the tail's energy is scaled
by ``1 / Q`` with the directivity factor ``Q = 1 / (a^2 + (1 - a)^2 / 3)`` (3 for the
cardioid): the source radiates 1/Q of the omni's power for the same on-axis pressure.
This ignores that the first late reflections still remember the source's orientation
(ISM order 3 covers the strongly oriented part). Mesh rooms support only the omni
source (ValueError otherwise: the image parity is defined for a shoebox). The omni
source (``directivity=None`` or pattern ``"omni"``) takes exactly the code path
without directivity, bit for bit.

Defaults
--------
* mode ``"hybrid"``: ISM order 3 (pra's recommended order for its hybrid simulator)
  plus ray tracing; ``"ism"``: ``max_order`` or ``min(inverse_sabine order, 20)``
  (the full Sabine order, 53 for the default room, means ~10^5 images; order 20 is
  ~6000 images, path lengths up to about 20 x the smallest room dimension);
  ``"anechoic"``: direct path only.
* ``t60``: absorption from ``pra.inverse_sabine`` (Sabine). The hybrid simulation of
  the default room reproduces this T60 within a few percent per band (see the tests),
  so no correction is applied (Eyring's absorption would give about 20 % too long
  decays with pra's ray tracer in a shoebox).
* ``rir_length_s``: ``1.2 * max T60 (Sabine, per band) + room diagonal / c``, i.e.
  at least 72 dB of decay after the direct sound for any source in the room; for
  ``"anechoic"`` the diagonal / c plus one short filter.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
import pyroomacoustics as pra
from pyroomacoustics.acoustics import antoni_magnitude_octave_filter_response

from sim.checks import sampling_rate
from sim.geometry import DEFAULT_FS, SPEED_OF_SOUND, Directions, fibonacci_grid

__all__ = ["HeadRoom", "SourceDirectivity", "DIRECTIVITY_PATTERNS", "DEFAULT_DIMENSIONS",
           "DEFAULT_HEAD_POSITION", "DEFAULT_T60", "SHOEBOX_WALLS"]

#: The default lab room (6 m x 5 m x 3 m, 90 m^3, a plausible small lab).
DEFAULT_DIMENSIONS = (6.0, 5.0, 3.0)
#: Head centre near the room centre, 1.2 m high (the study's robot head).
DEFAULT_HEAD_POSITION = (3.05, 2.45, 1.2)
#: The study's reverberation time, s.
DEFAULT_T60 = 0.4
#: pra's shoebox wall names (x: west/east, y: south/north, z: floor/ceiling).
SHOEBOX_WALLS = ("west", "east", "south", "north", "floor", "ceiling")

_MODES = ("hybrid", "ism", "anechoic")
_MARGIN = 0.01          # m, clearance of the head / source from walls and of source from head
_HYBRID_ORDER = 3
_ISM_ORDER_CAP = 20
_ALPHA_MIN = 0.01       # smallest absorption offered for a target T60 (longer is impractical)


def _pow2(x: float) -> int:
    return int(2 ** max(5, round(math.log2(max(x, 1.0)))))


#: First-order source patterns g = a + (1 - a) cos: name -> a.
DIRECTIVITY_PATTERNS = {"omni": 1.0, "subcardioid": 0.7, "cardioid": 0.5,
                        "hypercardioid": 0.25}


@dataclass(frozen=True)
class SourceDirectivity:
    """A frequency-independent first-order source pattern (see the module docstring).

    ``pattern`` one of :data:`DIRECTIVITY_PATTERNS`; ``facing`` the on-axis direction
    in the room frame (any non-zero 3-vector; stored normalised, as a tuple).
    """

    pattern: str = "omni"
    facing: tuple = (0.0, 1.0, 0.0)

    def __post_init__(self):
        if self.pattern not in DIRECTIVITY_PATTERNS:
            raise ValueError(f"directivity pattern must be one of "
                             f"{list(DIRECTIVITY_PATTERNS)}, got {self.pattern!r}")
        v = np.asarray(self.facing, dtype=float)
        n = float(np.linalg.norm(v)) if v.shape == (3,) else 0.0
        if v.shape != (3,) or not np.all(np.isfinite(v)) or n == 0.0:
            raise ValueError(f"directivity facing must be a non-zero 3-vector (room frame), "
                             f"got {self.facing!r}")
        object.__setattr__(self, "facing", tuple(float(x) for x in v / n))

    @classmethod
    def towards(cls, pattern: str, source, point) -> "SourceDirectivity":
        """A source at ``source`` facing ``point`` (e.g. the head centre)."""
        return cls(pattern, tuple(np.asarray(point, float) - np.asarray(source, float)))

    @property
    def a(self) -> float:
        return DIRECTIVITY_PATTERNS[self.pattern]

    @property
    def is_omni(self) -> bool:
        return self.pattern == "omni"

    @property
    def q(self) -> float:
        """Directivity factor Q = 1 / (a^2 + (1 - a)^2 / 3) (on-axis intensity over the
        mean intensity; 1 omni, 3 cardioid, 4 hypercardioid)."""
        a = self.a
        return 1.0 / (a * a + (1.0 - a) ** 2 / 3.0)

    def gain(self, vectors) -> np.ndarray:
        """Pattern g = a + (1 - a) cos for emission directions (K, 3) in the source
        frame (any length, non-zero)."""
        v = np.atleast_2d(np.asarray(vectors, dtype=float))
        cos = (v @ np.asarray(self.facing)) / np.linalg.norm(v, axis=1)
        return self.a + (1.0 - self.a) * cos


@dataclass(frozen=True)
class _Arrivals:
    positions: np.ndarray   # (K, 3) room frame, m (image sources)
    damping: np.ndarray     # (K, B) amplitude per band (B = 1: flat)
    orders: np.ndarray      # (K,)


class HeadRoom:
    """A head in a room: head-related RIRs from pra's ISM and ray tracing.

    Parameters
    ----------
    head : HeadModel
        ``transfer(freqs, directions, distance)`` (F, M, N), ``mic_positions``,
        ``n_mics``; ``radius`` if it has one (else the largest |mic_position|).
    dimensions : (Lx, Ly, Lz), optional
        Shoebox size in metres (corner at the origin). Default
        :data:`DEFAULT_DIMENSIONS` when no ``mesh`` is given.
    mesh : trimesh.Trimesh or path, optional
        A closed (watertight) room surface. Coplanar adjacent triangles are merged into
        polygon walls (named ``wall0``, ``wall1``, ... see :attr:`wall_names`).
    t60 : float, optional
        Target reverberation time in s; the absorption (uniform, all walls) follows
        from Sabine (``pra.inverse_sabine``). Exclusive with ``absorption``.
    absorption : float, str, pra.Material, list or dict, optional
        Energy absorption: a float (all walls, all bands), a list (one value per octave
        band from 125 Hz, all walls), a pra material name (e.g. ``"hard_surface"``) or
        ``pra.Material``, or a dict wall name -> any of these (every wall named).
    scattering : float or dict, optional
        Scattering coefficient(s) (pra, used by its ray tracer); default 0.
    head_position : (3,) m
        Head centre in the room frame (default :data:`DEFAULT_HEAD_POSITION` in the
        default room; required otherwise). It must clear every wall by the head radius
        + 1 cm; sources must be 1 cm inside the walls and outside radius + 1 cm.
    head_rotation : (3, 3)
        Head frame -> room frame (see :func:`sim.geometry.rotation_matrix`).
    fs : int
        Sampling rate in Hz.
    mode : {"hybrid", "ism", "anechoic"}
    max_order : int, optional
        Image source order (see the module docstring for the defaults).
    ray_tracing_params : dict, optional
        Passed to ``pra.Room.set_ray_tracing`` (n_rays, receiver_radius, energy_thres,
        time_thres, hist_bin_size); defaults are pra's, with time_thres = RIR length.
    air_absorption : bool
        pra's air absorption per octave band, on each arrival and on the tail.
    c : float
        Speed of sound, m/s.
    seed : int
        Seed of every random choice (pra's RNG and the tail noise).
    rir_length_s : float, optional
        RIR length in s (see the module docstring for the default).
    n_tail_directions : int
        Directions used to integrate the head's diffuse-field cross-spectra (1024).
    tail_method : {"covariance", "directions"}
    """

    def __init__(self, head, *, dimensions=None, mesh=None, t60=None, absorption=None,
                 scattering=None, head_position=None, head_rotation=np.eye(3),
                 fs=DEFAULT_FS, mode="hybrid", max_order=None, ray_tracing_params=None,
                 air_absorption=False, c=SPEED_OF_SOUND, seed=0, rir_length_s=None,
                 n_tail_directions=1024, tail_method="covariance"):
        self.head = head
        self.fs = sampling_rate(fs, whole=True)
        if mode not in _MODES:
            raise ValueError(f"mode must be one of {_MODES}, got {mode!r}")
        self.mode = mode
        if tail_method not in ("covariance", "directions"):
            raise ValueError(f"tail_method must be 'covariance' or 'directions', got {tail_method!r}")
        self.tail_method = tail_method
        if not (np.isfinite(c) and c > 0):
            raise ValueError(f"c (speed of sound) must be positive, got {c!r}")
        self.c = float(c)
        self.seed = int(seed)
        self.air_absorption = bool(air_absorption)
        self.n_tail_directions = int(n_tail_directions)

        pos = np.asarray(head.mic_positions, dtype=float)
        self.head_radius = float(getattr(head, "radius", np.max(np.linalg.norm(pos, axis=1))))

        # -- geometry ------------------------------------------------------------
        if mesh is not None and dimensions is not None:
            raise ValueError("give either dimensions (shoebox) or mesh, not both")
        self._mesh = None
        if mesh is not None:
            self._init_mesh(mesh)
        else:
            self._init_shoebox(DEFAULT_DIMENSIONS if dimensions is None else dimensions)

        # -- octave bands (pra's, same parameters as inside pra.Room) -------------
        self._ob = pra.AntoniOctaveFilterBank(
            fs=self.fs, n_fft=pra.constants.get("octave_bands_n_fft"),
            base_frequency=pra.constants.get("octave_bands_base_freq"), slope=0)
        self.octave_bands = np.asarray(self._ob.centers, dtype=float)

        # -- materials -----------------------------------------------------------
        self._sabine_order = None
        if t60 is not None and absorption is not None:
            raise ValueError("give either t60 or absorption, not both")
        if t60 is None and absorption is None:
            if mode != "anechoic":
                raise ValueError("give t60 (target reverberation time, s) or absorption")
            absorption = 1.0        # no reflection is simulated: the walls do not matter
        self.t60_target = None if t60 is None else self._check_t60(t60)
        if t60 is not None:
            absorption = self._absorption_for_t60(self.t60_target)
        self.materials = self._make_materials(absorption, scattering)
        self.absorption = {w: self._band_coeffs(m.energy_absorption)
                           for w, m in self.materials.items()}

        # -- head pose -------------------------------------------------------------
        if head_position is None:
            if self._mesh is None and tuple(self.dimensions) == DEFAULT_DIMENSIONS:
                head_position = DEFAULT_HEAD_POSITION
            else:
                raise ValueError("head_position is required")
        self.head_position = self._check_point(head_position, "head_position",
                                               self.head_radius + _MARGIN)
        R = np.asarray(head_rotation, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6) \
                or np.linalg.det(R) <= 0:
            raise ValueError("head_rotation must be a 3x3 rotation matrix (orthonormal, det +1)")
        self.head_rotation = R

        # -- orders, lengths ---------------------------------------------------------
        if max_order is not None and (int(max_order) != max_order or max_order < 0):
            raise ValueError(f"max_order must be a non-negative integer, got {max_order!r}")
        if mode == "anechoic":
            self.max_order = 0
        elif max_order is not None:
            self.max_order = int(max_order)
        elif mode == "hybrid":
            self.max_order = _HYBRID_ORDER
        else:
            so = self._sabine_order
            if so is None:
                so = pra.inverse_sabine(min(float(np.max(self.t60_sabine)), 50.0),
                                        self._bbox_dims(), self.c)[1] \
                    if np.all(np.isfinite(self.t60_sabine)) else _ISM_ORDER_CAP
            self.max_order = int(min(so, _ISM_ORDER_CAP))

        self.n_fft_short = _pow2(256 * self.fs / 16000)
        self.pre_delay = self.n_fft_short // 4
        self.n_fft_tail = _pow2(512 * self.fs / 16000)
        self._diag = float(np.linalg.norm(self._bbox_dims()))
        if rir_length_s is None:
            if mode == "anechoic":
                rir_length_s = self._diag / self.c + self.n_fft_short / self.fs
            else:
                t60max = float(np.max(self.t60_sabine)) if self.t60_target is None \
                    else self.t60_target
                rir_length_s = 1.2 * t60max + self._diag / self.c
        if not (np.isfinite(rir_length_s) and rir_length_s > 0):
            raise ValueError(f"rir_length_s must be positive, got {rir_length_s!r}")
        self.rir_length_s = float(rir_length_s)
        self.n_samples = int(math.ceil(self.rir_length_s * self.fs))

        rt = dict(receiver_radius=0.5, energy_thres=1e-7,
                  time_thres=self.rir_length_s + 0.05, hist_bin_size=0.004)
        if ray_tracing_params:
            unknown = set(ray_tracing_params) - {"n_rays", "receiver_radius", "energy_thres",
                                                 "time_thres", "hist_bin_size"}
            if unknown:
                raise ValueError(f"ray_tracing_params: unknown keys {sorted(unknown)}")
            rt.update(ray_tracing_params)
        self.ray_tracing_params = rt
        self._tail_mix = None
        self._air = None

    # ------------------------------------------------------------------ geometry
    def _init_shoebox(self, dimensions):
        d = np.asarray(dimensions, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.any(d <= 0):
            raise ValueError(f"dimensions must be three positive lengths in m, got {dimensions!r}")
        self.dimensions = d
        self.wall_names = list(SHOEBOX_WALLS)
        lx, ly, lz = d
        self.volume = float(lx * ly * lz)
        self.wall_areas = {"west": ly * lz, "east": ly * lz, "south": lx * lz,
                           "north": lx * lz, "floor": lx * ly, "ceiling": lx * ly}

    def _init_mesh(self, mesh):
        import trimesh
        if isinstance(mesh, (str, os.PathLike)):
            try:
                mesh = trimesh.load(mesh, force="mesh")
            except Exception as e:  # noqa: BLE001
                raise ValueError(f"mesh: cannot load {mesh!r}: {e}") from e
        if not isinstance(mesh, trimesh.Trimesh):
            raise ValueError(f"mesh must be a trimesh.Trimesh or a path, got {type(mesh).__name__}")
        if len(mesh.faces) < 4 or not mesh.is_watertight:
            raise ValueError("mesh: the room surface is not watertight (closed); "
                             "pyroomacoustics needs a closed room")
        if mesh.volume < 0:
            mesh = mesh.copy()
            mesh.invert()
        self._mesh = mesh
        self.dimensions = None
        polys = _mesh_polygons(mesh)
        self._polygons = polys
        self.wall_names = [f"wall{i}" for i in range(len(polys))]
        self.volume = float(mesh.volume)
        self.wall_areas = {n: _polygon_area(p) for n, p in zip(self.wall_names, polys)}
        self._triangles = mesh.triangles.copy()

    def _bbox_dims(self):
        if self._mesh is None:
            return self.dimensions
        lo, hi = self._mesh.bounds
        return hi - lo

    def _wall_distance(self, p):
        if self._mesh is None:
            return float(min(np.min(p), np.min(self.dimensions - p)))
        import trimesh
        tri = self._triangles
        cp = trimesh.triangles.closest_point(tri, np.repeat(p[None], len(tri), axis=0))
        return float(np.min(np.linalg.norm(cp - p, axis=1)))

    def _inside(self, p):
        if self._mesh is None:
            return bool(np.all(p > 0) and np.all(p < self.dimensions))
        return bool(self._pra_room(0, False).is_inside(p, include_borders=False))

    def _check_point(self, p, name, clearance):
        p = np.asarray(p, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"{name} must be a 3-vector in metres, got {p!r}")
        where = (f"the {self.dimensions[0]:g} x {self.dimensions[1]:g} x "
                 f"{self.dimensions[2]:g} m shoebox" if self._mesh is None else "the room mesh")
        if not self._inside(p):
            raise ValueError(f"{name} {p.tolist()} is outside {where}")
        dw = self._wall_distance(p)
        if dw < clearance:
            raise ValueError(f"{name} {p.tolist()} is {dw:.3f} m from a wall of {where}; "
                             f"it needs at least {clearance:.3f} m")
        return p

    # ------------------------------------------------------------------ materials
    def _check_t60(self, t60):
        try:
            t = float(t60)
        except (TypeError, ValueError):
            raise ValueError(f"t60 must be a number of seconds, got {t60!r}") from None
        if not (np.isfinite(t) and t > 0):
            raise ValueError(f"t60 must be positive, got {t60!r}")
        return t

    def _sabine_const(self):
        return 24 * np.log(10) * self.volume / (self.c * sum(self.wall_areas.values()))

    def _absorption_for_t60(self, t60):
        k = self._sabine_const()
        tmin, tmax = k / 1.0, k / _ALPHA_MIN
        size = (f"{self.dimensions[0]:g} x {self.dimensions[1]:g} x {self.dimensions[2]:g} m room"
                if self._mesh is None else f"{self.volume:.1f} m^3 mesh room")
        msg = (f"t60 = {t60:g} s cannot be reached in the {size}: with uniform absorption "
               f"the achievable range is {tmin:.3f} s <= t60 <= {tmax:.1f} s")
        if self._mesh is None:
            try:
                alpha, order = pra.inverse_sabine(t60, list(self.dimensions), self.c)
            except ValueError:
                raise ValueError(msg) from None
            self._sabine_order = int(order)
        else:
            alpha = k / t60
        if not (_ALPHA_MIN <= alpha <= 1.0):
            raise ValueError(msg)
        return float(alpha)

    def _material(self, spec, scat, name):
        if isinstance(spec, pra.Material):
            m = spec
            if scat is not None:
                m = pra.Material(dict(spec.energy_absorption), self._scat_spec(scat, name))
            return m
        if isinstance(spec, str):
            try:
                return pra.Material(spec, self._scat_spec(scat, name))
            except KeyError:
                raise ValueError(f"absorption[{name!r}]: unknown pyroomacoustics material "
                                 f"{spec!r}") from None
        a = np.atleast_1d(np.asarray(spec, dtype=float))
        if a.ndim != 1 or a.size < 1 or not np.all(np.isfinite(a)) \
                or np.any(a < 0) or np.any(a > 1):
            raise ValueError(f"absorption[{name!r}] must be energy absorption coefficients "
                             f"in [0, 1], got {spec!r}")
        if a.size == 1:
            return pra.Material(float(a[0]), self._scat_spec(scat, name))
        if a.size > len(self.octave_bands):
            raise ValueError(f"absorption[{name!r}]: at most {len(self.octave_bands)} octave "
                             f"bands ({self.octave_bands.tolist()} Hz), got {a.size}")
        ea = {"coeffs": a.tolist(), "center_freqs": self.octave_bands[:a.size].tolist()}
        return pra.Material(ea, self._scat_spec(scat, name))

    def _scat_spec(self, scat, name):
        if scat is None:
            return None
        if isinstance(scat, dict):
            scat = scat.get(name, 0.0)
        if isinstance(scat, str):
            return scat
        s = np.atleast_1d(np.asarray(scat, dtype=float))
        if np.any(s < 0) or np.any(s > 1):
            raise ValueError(f"scattering[{name!r}] must lie in [0, 1], got {scat!r}")
        if s.size == 1:
            return float(s[0])
        return {"coeffs": s.tolist(), "center_freqs": self.octave_bands[:s.size].tolist()}

    def _make_materials(self, absorption, scattering):
        if isinstance(absorption, dict):
            missing = [w for w in self.wall_names if w not in absorption]
            extra = [w for w in absorption if w not in self.wall_names]
            if missing or extra:
                raise ValueError(f"absorption: walls are {self.wall_names}; missing {missing}, "
                                 f"unknown {extra}")
            mats = {w: self._material(absorption[w], scattering, w) for w in self.wall_names}
        else:
            mats = {w: self._material(absorption, scattering, w) for w in self.wall_names}
        if not pra.Material.all_flat(mats):
            for m in mats.values():
                m.resample(self._ob)
        return mats

    def _band_coeffs(self, d):
        c = np.asarray(d["coeffs"], dtype=float)
        if c.size == 1:
            return np.full(len(self.octave_bands), float(c[0]))
        if c.size == len(self.octave_bands):
            return c
        return np.asarray(self._ob(**d), dtype=float)

    @property
    def t60_sabine(self) -> np.ndarray:
        """Sabine reverberation time per octave band (:attr:`octave_bands`), s."""
        k = 24 * np.log(10) * self.volume / self.c
        a = sum(self.wall_areas[w] * self.absorption[w] for w in self.wall_names)
        with np.errstate(divide="ignore"):
            return np.where(a > 0, k / np.maximum(a, 1e-300), np.inf)

    # ------------------------------------------------------------------ pra rooms
    def _pra_room(self, max_order, ray_tracing, air=None):
        air = self.air_absorption if air is None else air
        kw = dict(fs=self.fs, max_order=int(max_order), air_absorption=air,
                  ray_tracing=ray_tracing, use_rand_ism=False)
        if self._mesh is None:
            room = pra.ShoeBox(self.dimensions, materials=dict(self.materials), **kw)
        else:
            walls = []
            for name, poly in zip(self.wall_names, self._polygons):
                m = self.materials[name]
                walls.append(pra.wall_factory(np.ascontiguousarray(poly.T, dtype=np.float32),
                                              m.absorption_coeffs, m.scattering_coeffs, name))
            room = pra.Room(walls, **kw)
        room.set_sound_speed(self.c)
        if ray_tracing:
            room.set_ray_tracing(**self.ray_tracing_params)
        return room

    def _air_coeffs(self):
        if self._air is None:
            room = self._pra_room(0, False, air=True)
            self._air = np.asarray(room.air_absorption, dtype=float)
        return self._air

    # ------------------------------------------------------------------ public API
    def check_source(self, source_position) -> np.ndarray:
        """Validate a source position (inside the room, outside the head); returns it."""
        s = self._check_point(source_position, "source_position", _MARGIN)
        d = float(np.linalg.norm(s - self.head_position))
        if d <= self.head_radius + _MARGIN:
            raise ValueError(f"source_position {s.tolist()} is {d:.3f} m from the head centre, "
                             f"inside the head (radius {self.head_radius:.4f} m + "
                             f"{_MARGIN} m margin)")
        return s

    def rir(self, source_position, directivity: SourceDirectivity | None = None) -> np.ndarray:
        """Head-related RIR from a point source to the N microphones, (N, T) float64.

        ``directivity``: a :class:`SourceDirectivity` (None: omnidirectional); see the
        module docstring. Non-omni patterns need a shoebox room.
        """
        if directivity is not None and not isinstance(directivity, SourceDirectivity):
            raise TypeError(f"directivity must be a SourceDirectivity or None, "
                            f"got {type(directivity).__name__}")
        if directivity is None or directivity.is_omni:
            return self._rir(source_position)
        if self._mesh is not None:
            raise ValueError(f"directivity {directivity.pattern!r}: directional sources are "
                             "not supported in mesh rooms (only in shoeboxes); use pattern "
                             "'omni'")
        return self._rir(source_position, directivity)

    def image_gains(self, source, images, directivity: SourceDirectivity) -> np.ndarray:
        """The pattern value of each shoebox image (K, 3) of ``source``: the direction
        image -> head un-mirrored into the real source's frame (per axis: flipped if the
        image has an odd number of reflections on that axis)."""
        s = np.asarray(source, dtype=float)
        img = np.atleast_2d(np.asarray(images, dtype=float))
        L2 = 2.0 * np.asarray(self.dimensions, dtype=float)

        def off(x):                      # distance of x/(2L) from the nearest integer
            q = x / L2
            return np.abs(q - np.round(q))
        odd = off(img + s) < off(img - s)                 # (K, 3)
        d = self.head_position - img
        d = np.where(odd, -d, d)
        return directivity.gain(d)

    def _rir(self, source_position, directivity=None) -> np.ndarray:
        s = self.check_source(source_position)
        pra.random.seed(self.seed)
        hist = None
        if self.mode == "anechoic":
            arr = _Arrivals(s[None, :], np.ones((1, 1)), np.zeros(1, dtype=int))
        else:
            room = self._pra_room(self.max_order, self.mode == "hybrid")
            room.add_microphone(self.head_position)
            room.add_source(s)
            room.image_source_model()
            src = room.sources[0]
            vis = np.asarray(room.visibility[0][0], dtype=bool)
            if src.images is None or not np.any(vis):
                arr = _Arrivals(np.zeros((0, 3)), np.zeros((0, 1)), np.zeros(0, dtype=int))
            else:
                imgs = np.asarray(src.images, dtype=float).T[vis]
                orders = np.asarray(src.orders)[vis]
                damp = np.asarray(src.damping, dtype=float).T[vis]
                imgs[orders == 0] = s       # exact float64 direct path
                arr = _Arrivals(imgs, damp, orders)
            if self.mode == "hybrid":
                room.ray_tracing()
                hist = np.asarray(room.rt_histograms[0][0][0], dtype=float)
        if directivity is not None and len(arr.orders):
            g = self.image_gains(s, arr.positions, directivity)
            arr = _Arrivals(arr.positions, arr.damping * g[:, None], arr.orders)
        out = self._early(arr)
        if hist is not None:
            if directivity is not None:
                hist = hist / directivity.q           # radiated power (see the docstring)
            out += self._tail(hist, room.rt_args["hist_bin_size_samples"], s)
        return out

    def rirs(self, source_positions) -> list:
        """:meth:`rir` for each of a list of source positions."""
        return [self.rir(p) for p in source_positions]

    def omni_rir(self, source_position, positions=None, align=True) -> np.ndarray:
        """pyroomacoustics' own RIRs for omni microphones, for comparisons, (P, T).

        ``positions`` (P, 3) room frame; default: the head's microphone positions
        (head removed). Same ISM order, ray tracing, materials and seed. With
        ``align`` (default) pra's output is put on our conventions: its
        ``frac_delay_length // 2`` samples of delay removed, scaled by 1/(4 pi)
        (pra's direct path is 1/r) and cut / zero-padded to ``n_samples``; pra's
        10 Hz high-pass stays.
        """
        s = self.check_source(source_position)
        if positions is None:
            positions = self.head_position + np.asarray(self.head.mic_positions) @ self.head_rotation.T
        P = np.atleast_2d(np.asarray(positions, dtype=float))
        pra.random.seed(self.seed)
        room = self._pra_room(self.max_order, self.mode == "hybrid")
        room.add_microphone_array(P.T)
        room.add_source(s)
        room.compute_rir()
        rirs = [np.asarray(r[0], dtype=float) for r in room.rir]
        if not align:
            n = max(len(r) for r in rirs)
            return np.stack([np.pad(r, (0, n - len(r))) for r in rirs])
        d = pra.constants.get("frac_delay_length") // 2
        out = np.zeros((len(rirs), self.n_samples))
        for i, r in enumerate(rirs):
            r = r[d:self.n_samples + d] / (4 * np.pi)
            out[i, :len(r)] = r
        return out

    # ------------------------------------------------------------------ early part
    def _band_gain(self, n_fft, damping):
        """Zero-phase gains (K, F) on an n_fft grid from per-band amplitudes (K, B)."""
        B = damping.shape[1]
        if B == 1:
            return np.repeat(damping, n_fft // 2 + 1, axis=1)
        g2 = self._band_filters(n_fft) ** 2             # (B, F)
        return damping @ g2

    def _band_filters(self, n_fft):
        G = antoni_magnitude_octave_filter_response(
            n_fft, self._ob.centers, self._ob.bands, self.fs, self._ob.overlap_ratio,
            self._ob.slope)[0]
        return np.asarray(G, dtype=float)

    def head_frame_directions(self, vectors) -> Directions:
        """Room-frame vectors (K, 3) -> head-frame directions of arrival."""
        return Directions.from_vectors(np.asarray(vectors) @ self.head_rotation)

    def _early(self, arr: _Arrivals, chunk=1024) -> np.ndarray:
        N, T, fs = self.head.n_mics, self.n_samples, self.fs
        ns, P = self.n_fft_short, self.pre_delay
        F = ns // 2 + 1
        f = np.arange(F) * fs / ns
        taper = np.ones(F)
        f1, f2 = 0.9 * fs / 2, fs / 2
        band = f > f1
        taper[band] = 0.5 * (1 + np.cos(np.pi * (f[band] - f1) / (f2 - f1)))
        out = np.zeros((N, T + ns))
        v = arr.positions - self.head_position
        r = np.linalg.norm(v, axis=1)
        start = np.floor(r / self.c * fs).astype(np.int64) - P
        keep = start < T
        if not np.any(keep):
            return out[:, :T]
        v, r, start, damp = v[keep], r[keep], start[keep], arr.damping[keep]
        frac = r / self.c * fs - np.floor(r / self.c * fs)
        if self.air_absorption:
            air = self._air_coeffs()
            damp = np.broadcast_to(damp, (len(r), len(air))) * np.exp(-0.5 * air[None] * r[:, None])
        gains = self._band_gain(ns, damp) / (4 * np.pi * r[:, None])      # (K, F)
        for k0 in range(0, len(r), chunk):
            sl = slice(k0, k0 + chunk)
            dirs = self.head_frame_directions(v[sl])
            H = self._transfer(f, dirs, r[sl])                              # (F, K, N)
            ph = np.exp(-2j * np.pi * np.outer(frac[sl] + P, np.arange(F)) / ns)  # (K, F)
            spec = H * (gains[sl] * ph * taper).T[:, :, None]
            h = np.fft.irfft(spec, n=ns, axis=0)                            # (ns, K, N)
            idx = start[sl, None] + np.arange(ns)[None, :]                  # (K, ns)
            ok = idx >= 0
            idx = np.where(ok, idx, 0)
            for n in range(N):
                w = np.where(ok, h[:, :, n].T, 0.0)
                out[n] += np.bincount(idx.ravel(), weights=w.ravel(), minlength=T + ns)[:T + ns]
        return out[:, :T]

    def _transfer(self, f, dirs, r):
        try:
            H = np.asarray(self.head.transfer(f, dirs, r))
            if not np.all(np.isfinite(H[0])):
                raise ValueError
        except ValueError:
            H1 = np.asarray(self.head.transfer(f[1:], dirs, r))
            H = np.concatenate([np.abs(H1[:1]), H1], axis=0)
        H = np.array(H, dtype=complex)
        H[0] = H[0].real
        return H

    # ------------------------------------------------------------------ late tail
    @property
    def tail_distance(self) -> float:
        """Source distance at which the head is evaluated for the diffuse tail, m."""
        return max(5.0, (self.max_order + 1) * float(np.min(self._bbox_dims())))

    def tail_directions(self) -> Directions:
        """Head-frame directions used for the diffuse tail (Fibonacci, weights 4pi/M)."""
        return fibonacci_grid(self.n_tail_directions)

    def diffuse_cross_spectra(self, freqs_hz, directions: Directions | None = None):
        """The head's diffuse-field cross-spectral matrix C (F, N, N), normalised so an
        omni at the centre has C = 1: ``C = (1/4pi) sum_m w_m H_m H_m^H``."""
        d = self.tail_directions() if directions is None else directions
        w = d.weights if d.weights is not None else np.full(d.n, 4 * np.pi / d.n)
        H = np.asarray(self.head.transfer(freqs_hz, d, self.tail_distance))  # (F, M, N)
        return np.einsum("fmn,fmk,m->fnk", H, H.conj(), w / (4 * np.pi))

    def _tail_mixing(self):
        if self._tail_mix is None:
            nt = self.n_fft_tail
            f = np.arange(nt // 2 + 1) * self.fs / nt
            f[0] = f[1] * 1e-3
            if self.tail_method == "covariance":
                C = self.diffuse_cross_spectra(f)
                lam, U = np.linalg.eigh(C)
                self._tail_mix = U * np.sqrt(np.maximum(lam, 0.0))[:, None, :]   # (F, N, N)
            else:
                d = self.tail_directions()
                H = np.asarray(self.head.transfer(f, d, self.tail_distance))   # (F, M, N)
                self._tail_mix = np.transpose(H, (0, 2, 1)) * np.sqrt(d.weights / (4 * np.pi))
        return self._tail_mix

    def _tail(self, hist, hbss, source):
        fs, T, nt = self.fs, self.n_samples, self.n_fft_tail
        hop = nt // 4
        hist = hist / (4 * np.pi) ** 2                   # pra units (1/r) -> ours (1/(4 pi r))
        B, nb = hist.shape
        nz = np.nonzero(hist.sum(axis=0))[0]
        N = self.head.n_mics
        if nz.size == 0:
            return np.zeros((N, T))
        t_bins = (np.arange(nb) + 0.5) * hbss            # bin centres, samples
        n_frames = int(math.ceil(T / hop)) + 4
        t_frames = np.arange(n_frames) * hop             # frame centres, samples
        if self.air_absorption:
            air = self._air_coeffs()
            hist = np.broadcast_to(hist, (len(air), nb)) \
                * np.exp(-air[:, None] * self.c * t_bins[None] / fs)
            B = len(air)
        # energy per sample at the frame centres, per band (pra: linear interpolation)
        e = np.stack([np.interp(t_frames, t_bins, hist[b] / hbss, left=0.0, right=0.0)
                      for b in range(B)])                # (B, K)
        e[:, t_frames < nz[0] * hbss] = 0.0
        F = nt // 2 + 1
        if B == 1:
            S = np.repeat(e.T, F, axis=1)                # (K, F)
        else:
            S = e.T @ (self._band_filters(nt) ** 2)      # (K, F)
        S *= nt                                          # E|X_f|^2 for per-sample variance
        L = self._tail_mixing()                          # (F, N, Q)
        Q = L.shape[2]
        active = np.nonzero(S.max(axis=1) > 0)[0]
        key = np.round(np.asarray(source) * 1e4).astype(np.int64) % (2 ** 32)
        rng = np.random.default_rng([self.seed, *key.tolist()])
        K = active.size
        Z = rng.standard_normal((K, F, Q, 2)).view(np.complex128)[..., 0] / np.sqrt(2)
        Z[:, 0] = 0.0
        Z[:, -1] = 0.0
        Z *= np.sqrt(S[active])[:, :, None]
        Y = np.einsum("fnq,kfq->knf", L, Z)              # (K, N, F)
        y = np.fft.irfft(Y, n=nt, axis=2)                # (K, N, nt)
        win = np.sin(np.pi * (np.arange(nt) + 0.5) / nt) ** 2
        win /= np.sqrt((win.reshape(4, hop) ** 2).sum(axis=0).mean())   # sum of squares = 1
        y *= win
        out = np.zeros((N, (n_frames + 4) * hop + nt))
        starts = t_frames[active] - nt // 2 + 2 * hop    # shifted by 2 hops to stay >= 0
        for j in range(4):                               # frames j, j+4, ... never overlap
            sel = np.nonzero((active % 4) == j)[0]
            if sel.size == 0:
                continue
            idx = (starts[sel, None] + np.arange(nt)).ravel()
            out[:, idx] += np.transpose(y[sel], (1, 0, 2)).reshape(N, -1)
        return out[:, 2 * hop:2 * hop + T]


# ---------------------------------------------------------------------- mesh helpers
def _polygon_area(p):
    return 0.5 * float(np.linalg.norm(np.sum(np.cross(p, np.roll(p, -1, axis=0)), axis=0)))


def _mesh_polygons(mesh):
    """Walls of a watertight trimesh: coplanar adjacent triangles merged into polygons
    (vertex loops in the faces' winding); a facet whose boundary is not a single loop
    stays as triangles. Returns a list of (n_i, 3) arrays."""
    faces = mesh.faces
    V = np.asarray(mesh.vertices, dtype=float)
    used = np.zeros(len(faces), dtype=bool)
    polys = []
    for facet in mesh.facets:
        edges = {}
        for fi in facet:
            a, b, c = faces[fi]
            for e in ((a, b), (b, c), (c, a)):
                edges[e] = True
        bnd = {a: b for (a, b) in edges if (b, a) not in edges}
        if not bnd:
            continue
        start = next(iter(bnd))
        loop, cur = [start], bnd[start]
        while cur != start and len(loop) <= len(bnd):
            loop.append(cur)
            cur = bnd.get(cur, start)
        if len(loop) != len(bnd):
            continue
        pts = V[loop]
        # drop collinear vertices
        keep = []
        for i in range(len(pts)):
            d1 = pts[i] - pts[i - 1]
            d2 = pts[(i + 1) % len(pts)] - pts[i]
            if np.linalg.norm(np.cross(d1, d2)) > 1e-9 * (np.linalg.norm(d1) * np.linalg.norm(d2) + 1e-300):
                keep.append(i)
        polys.append(pts[keep])
        used[facet] = True
    for fi in np.nonzero(~used)[0]:
        polys.append(V[faces[fi]])
    return polys
