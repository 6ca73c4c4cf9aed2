"""The interface every head model implements, and the checks they share.

A head model maps (frequency, direction of arrival) to the complex transfer functions
of its N microphones:

``transfer(freqs_hz, directions, distance=None) -> ndarray, complex, shape (F, M, N)``

* normalised to the free-field pressure that the same source would produce at the
  head centre with the head absent, so ``transfer -> 1`` as ``f -> 0`` for a head
  that is acoustically small at low frequencies;
* DTFT sign convention of the study: a delay ``tau`` multiplies by
  ``exp(-1j * 2 * pi * f * tau)``; a microphone nearer the source than the head centre
  therefore has a phase *lead*;
* ``distance`` (metres, scalar or shape (M,)) is the source distance from the head
  centre; ``None`` means the model's own default (plane wave, or the distance at which
  a measured head was measured). Models that cannot vary the distance document what
  they do with it.

Attributes every model has: ``mic_positions_m`` (N, 3) in metres in the head frame,
``n_mics``, and ``describe() -> str``, one line for reports.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from sim.checks import check_freqs  # its home is sim.checks; kept here for callers
from sim.geometry import FRONT, Directions

__all__ = ["HeadModel", "check_freqs", "check_distance", "nearest_mic", "frontmost_mic"]


@runtime_checkable
class HeadModel(Protocol):
    """Structural type of a head model (see the module docstring for the contract)."""

    mic_positions_m: np.ndarray

    @property
    def n_mics(self) -> int: ...

    def describe(self) -> str: ...

    def transfer(self, freqs_hz, directions: Directions, distance=None) -> np.ndarray: ...


def check_distance(distance, n_directions: int, *, minimum: float = 0.0) -> np.ndarray | None:
    """Validate a source distance (scalar or one per direction) in metres.

    Returns ``None`` for ``None``, else an array of shape (n_directions,).
    """
    if distance is None:
        return None
    r = np.asarray(distance, dtype=float)
    if r.ndim == 0:
        r = np.full(n_directions, float(r))
    if r.shape != (n_directions,):
        raise ValueError(
            f"distance must be a scalar or have one entry per direction ({n_directions}), "
            f"got shape {r.shape}"
        )
    if not np.all(np.isfinite(r)) or np.any(r <= minimum):
        raise ValueError(
            f"source distance must be finite and greater than {minimum:g} m "
            f"(got minimum {np.min(r):g} m)"
        )
    return r


def nearest_mic(head, direction: Directions) -> int:
    """Index of the microphone whose position (seen from the head centre) is nearest in
    angle to ``direction`` (length 1); ties go to the lowest index."""
    pos = np.asarray(head.mic_positions_m, dtype=float)
    norm = np.linalg.norm(pos, axis=1)
    cos = np.where(norm > 0, pos @ direction.vectors[0] / np.where(norm > 0, norm, 1.0), -np.inf)
    return int(np.argmax(np.round(cos, 12)))


def frontmost_mic(head) -> int:
    """Index of the microphone nearest the facing direction +y of the head frame (the
    study's input microphone): microphone 0 (forehead) of ``nao_like``, LOCATA's
    microphone 2 (index 1) of ``ears``."""
    return nearest_mic(head, FRONT)
