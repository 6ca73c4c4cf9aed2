"""A costly head model tabulated once on a direction grid, then interpolated like a
measured one.

Why: the BEM head (:class:`sim.head.mesh.MeshHead`) evaluates any direction and
distance by a surface integral, which costs about 0.3 ms per direction, microphone
set and frequency on its 642-vertex mesh. The room engines ask for every image source
at every frequency of their FFT grid, hundreds of directions per arrival set, for
every scene: hours for a study. :class:`TabulatedHead` evaluates the head once on a
grid (default :func:`sim.geometry.sphere_grid` of 5 deg, the 2-D design grid, so the
designs see the head's own values there), as ``n_taps`` impulse responses at ``fs``,
keeps them in the cache (kind ``head_table``, keyed by the head's content
fingerprint and the table's parameters), and answers every later request from them
by :class:`sim.head.sofa_interp.MeasuredGrid`: the nearest tabulated direction, or a
spherical-harmonic fit -- exactly what a SOFA head does with a measurement.

What changes against the head itself: every source is seen at the table's distance
(the head's ``source_distance``: the design distance, 1.1 m in the study), as for a
measured head; and a direction off the grid takes its nearest grid direction's value
(at most half the grid step away: 2.5 deg for 5 deg) unless ``interpolation`` is
``"spherical_harmonics"``.
"""

from __future__ import annotations

import numpy as np

from sim.checks import check_freqs, sampling_rate
from sim.geometry import Directions, sphere_grid
from sim.head.base import check_distance
from sim.head.sofa_interp import MeasuredGrid, default_sh_order

__all__ = ["TabulatedHead", "DEFAULT_TABLE_TAPS", "DEFAULT_TABLE_STEP_DEG", "CACHE_KIND"]

#: Impulse responses of the table, samples: 16 ms at 16 kHz, 62.5 Hz between bins; a
#: head's response (its lead, the creeping waves, a torso's reflection within 2 ms)
#: fits well inside, with the modelling delay of ``n_taps // 4`` before it.
DEFAULT_TABLE_TAPS = 256
#: Direction grid step, deg (the 2-D design grid's).
DEFAULT_TABLE_STEP_DEG = 5.0
CACHE_KIND = "head_table"


class TabulatedHead:
    """``head`` evaluated on a direction grid and read back by interpolation.

    Parameters
    ----------
    head : HeadModel
        The model to tabulate (its ``transfer`` is called once, at the rfft bins of
        ``n_taps`` at ``fs``, on ``directions``, at ``head.source_distance``).
    fs : float
        Sampling rate of the table, Hz; requests up to ``fs / 2``.
    n_taps : int
        Impulse response length, samples (:data:`DEFAULT_TABLE_TAPS`).
    directions : Directions, optional
        The grid (default ``sphere_grid(DEFAULT_TABLE_STEP_DEG)``).
    interpolation : {"nearest", "spherical_harmonics"}
    cache : sim.cache.Cache, optional
        Where the table is kept (default ``Cache()``).
    """

    def __init__(self, head, fs: float = 16000, n_taps: int = DEFAULT_TABLE_TAPS,
                 directions: Directions | None = None, interpolation: str = "nearest",
                 cache=None):
        from sim.head.sofa_write import impulse_responses

        if interpolation not in ("nearest", "spherical_harmonics"):
            raise ValueError(f"unknown interpolation {interpolation!r}; use 'nearest' or "
                             "'spherical_harmonics'")
        if int(n_taps) != n_taps or n_taps < 8 or n_taps % 2:
            raise ValueError(f"n_taps must be an even integer >= 8, got {n_taps}")
        self.head = head
        self.fs = sampling_rate(fs)
        self.n_taps = int(n_taps)
        self.directions = sphere_grid(DEFAULT_TABLE_STEP_DEG) if directions is None \
            else directions
        self.interpolation = interpolation
        self.mic_positions_m = np.asarray(head.mic_positions_m, dtype=float)
        self.source_distance = getattr(head, "source_distance", None)
        self.radius = float(getattr(head, "radius", np.max(np.linalg.norm(
            self.mic_positions_m, axis=1))))
        self.delay_samples = self.n_taps // 4
        if cache is None:
            from sim.cache import Cache

            cache = Cache()
        key = self._key()
        hit = cache.load(CACHE_KIND, key) if cache.enabled else None
        if hit is not None:
            hrirs = hit["hrirs"]
        else:
            hrirs = impulse_responses(head, self.directions, self.fs, self.n_taps,
                                      self.delay_samples, None, len(self.mic_positions_m))
            if cache.enabled:
                cache.store(CACHE_KIND, key, {"hrirs": hrirs})
        self.grid = MeasuredGrid(self.directions, hrirs, self.fs,
                                 self.delay_samples / self.fs,
                                 default_sh_order(self.directions.n), 1e-6)

    def _key(self) -> dict:
        from sim.cache import head_fingerprint

        return {"head": head_fingerprint(self.head), "fs": self.fs, "n_taps": self.n_taps,
                "directions": self.directions.vectors, "delay": self.delay_samples}

    @property
    def n_mics(self) -> int:
        """Number of microphones N."""
        return len(self.mic_positions_m)

    def content_fingerprint(self) -> str:
        """SHA-256 of the table's inputs and the interpolation (for the cache keys)."""
        from sim.cache import key_of

        return key_of("tabulated_head", {**self._key(), "interpolation": self.interpolation})

    def describe(self) -> str:
        """One line for reports: the head, the grid, the table, the interpolation."""
        return (f"{self.head.describe()}; tabulated on {self.directions.n} directions, "
                f"{self.n_taps} taps at {self.fs:g} Hz, every source at the table's "
                f"distance, {self.interpolation} interpolation")

    def transfer(self, freqs_hz, directions: Directions, distance=None) -> np.ndarray:
        """Transfer functions (F, M, N) from the table; ``distance`` is validated and
        ignored (the table holds the head's ``source_distance``)."""
        f = check_freqs(freqs_hz)
        if np.any(f > self.fs / 2 * (1 + 1e-12)):
            raise ValueError(f"frequencies up to {f.max():g} Hz requested, above the "
                             f"table's Nyquist frequency {self.fs / 2:g} Hz")
        if not isinstance(directions, Directions):
            raise ValueError("directions must be a sim.geometry.Directions")
        d = None if distance is None else np.where(
            np.isposinf(np.broadcast_to(np.asarray(distance, float), (directions.n,))),
            1e9, distance)
        check_distance(d, directions.n)
        if self.interpolation == "nearest":
            idx, _ = self.grid.nearest(directions)
            return self.grid.nearest_transfer(f, idx)
        return self.grid.sh_transfer(f, directions)

    def __repr__(self) -> str:
        return (f"TabulatedHead({self.head!r}, M={self.directions.n}, n_taps={self.n_taps}, "
                f"fs={self.fs:g}, interpolation={self.interpolation!r})")
