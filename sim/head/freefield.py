"""Microphones in free field: pure propagation, no head."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.checks import check_freqs
from sim.geometry import SPEED_OF_SOUND, Directions
from sim.head.base import check_distance

__all__ = ["FreeFieldArray", "free_field_transfer"]


def free_field_transfer(freqs_hz, directions: Directions, mic_positions_m,
                        distance=None, c: float = SPEED_OF_SOUND) -> np.ndarray:
    """Free-field transfer functions relative to the array origin, shape (F, M, N).

    Plane wave (``distance=None``): ``exp(+1j k u.r_n)`` (the microphone nearer the
    source leads). Point source at ``distance`` r_s from the origin: the ratio of the
    monopole fields at the microphone and at the origin,
    ``r_s / |r_s u - r_n| * exp(-1j k (|r_s u - r_n| - r_s))``.

    Parameters
    ----------
    freqs_hz : array_like, shape (F,)
        Frequencies in Hz (>= 0).
    directions : Directions
        M directions of arrival.
    mic_positions_m : array_like, shape (N, 3)
        Microphone positions in metres.
    distance : float or array_like of shape (M,), optional
        Source distance from the origin in metres; ``None`` for plane waves.
    c : float
        Speed of sound in m/s.
    """
    f = check_freqs(freqs_hz)
    pos = np.asarray(mic_positions_m, dtype=float)
    k = 2 * np.pi * f / c
    u = directions.vectors
    r = check_distance(distance, directions.n)
    if r is None:
        path = -(u @ pos.T)                                       # (M, N) extra path, m
        gain = 1.0
    else:
        src = r[:, None] * u                                      # (M, 3)
        dist = np.linalg.norm(src[:, None, :] - pos[None, :, :], axis=2)  # (M, N)
        if np.any(dist <= 0):
            raise ValueError("a point source coincides with a microphone")
        path = dist - r[:, None]
        gain = (r[:, None] / dist)[None]
    return gain * np.exp(-1j * k[:, None, None] * path[None])


@dataclass(frozen=True, eq=False)
class FreeFieldArray:
    """The microphones of a head array with the head removed (pure delays).

    Useful to study the mismatch of a free-field design used on a real head.

    Parameters
    ----------
    mic_positions_m : array_like, shape (N, 3)
        Microphone positions in metres, head frame.
    source_distance : float, optional
        Default source distance in metres; ``None`` (plane waves) by default.
    c : float
        Speed of sound, m/s.
    layout : str
        Where the positions come from (for :meth:`describe`).
    """

    mic_positions_m: np.ndarray
    source_distance: float | None = None
    c: float = SPEED_OF_SOUND
    layout: str = field(default="", repr=False)

    def __post_init__(self):
        pos = np.atleast_2d(np.asarray(self.mic_positions_m, dtype=float))
        if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 1:
            raise ValueError(f"mic_positions_m must have shape (N, 3), got {pos.shape}")
        object.__setattr__(self, "mic_positions_m", pos)

    @property
    def n_mics(self) -> int:
        """Number of microphones N."""
        return self.mic_positions_m.shape[0]

    def describe(self) -> str:
        """One line for reports: microphones, their extent, layout, distance."""
        extent = 1e3 * float(np.max(np.linalg.norm(self.mic_positions_m, axis=1)))
        src = ("plane waves" if self.source_distance is None
               else f"designed for a source at {self.source_distance:g} m")
        name = f" ({self.layout})" if self.layout else ""
        return (f"free field (no head), {self.n_mics} microphones{name} within "
                f"{extent:.1f} mm of the centre, {src}")

    def transfer(self, freqs_hz, directions: Directions, distance=None) -> np.ndarray:
        """Complex transfer functions, shape (F, M, N); see :func:`free_field_transfer`."""
        if distance is None:
            distance = self.source_distance
        return free_field_transfer(freqs_hz, directions, self.mic_positions_m, distance, self.c)
