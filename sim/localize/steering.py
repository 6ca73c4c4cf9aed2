"""Steering vectors of the localisers: the head's transfer functions, or free-field delays.

A localiser compares what the microphones record with what a source in each candidate
direction would produce. On the head that is the head's own transfer function
``head.transfer`` (diffraction, shadowing, the rigid sphere's 1.5x low-frequency phase
lead); the free-field baseline uses the same microphone positions with the head removed
(:class:`sim.head.freefield.FreeFieldArray`), i.e. pure delays, as ODAS and
pyroomacoustics' DOA module assume.

Two normalisations, one per estimator family:

* ``"unit"``: each vector ``a(f, d)`` scaled to unit Euclidean norm over the
  microphones (MUSIC: the projection ``|a^H E|^2`` then lies in [0, 1]);
* ``"phase"``: each element scaled to unit modulus, ``a_n / |a_n|`` (SRP-PHAT: the
  PHAT-whitened data keep only the phase of every channel, so the matched steering is
  the phase of the head's response; for the free-field array this is the classical
  SRP-PHAT steering ``exp(+j 2 pi f u.r_n / c)``).

Arrays are (frequency, direction, microphone), as everywhere in headroom.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from sim.geometry import Directions
from sim.head.freefield import FreeFieldArray

__all__ = ["NORMALISATIONS", "freefield_array", "steering_vectors", "SteeringCache"]

#: Steering normalisations (see the module docstring).
NORMALISATIONS = ("unit", "phase")
_TINY = 1e-300


def freefield_array(head) -> FreeFieldArray:
    """The head's microphones in free field (plane waves): the baseline that ignores
    the head."""
    return FreeFieldArray(np.asarray(head.mic_positions_m, dtype=float))


def steering_vectors(head, freqs_hz, directions: Directions, *, freefield: bool = False,
                     normalisation: str = "unit") -> np.ndarray:
    """Normalised steering vectors, complex, shape (F, M, N).

    Parameters
    ----------
    head : HeadModel
        The head whose microphones record (its ``transfer`` at its default distance).
    freqs_hz : array_like, shape (F,)
        Frequencies in Hz.
    directions : Directions
        M candidate directions, head frame.
    freefield : bool
        True: the free-field array of the same microphones instead of the head.
    normalisation : {"unit", "phase"}
        See the module docstring.
    """
    if normalisation not in NORMALISATIONS:
        raise ValueError(f"normalisation must be one of {', '.join(NORMALISATIONS)}, "
                         f"got {normalisation!r}")
    model = freefield_array(head) if freefield else head
    a = np.asarray(model.transfer(freqs_hz, directions), dtype=complex)
    if normalisation == "phase":
        return a / np.maximum(np.abs(a), _TINY)
    return a / np.maximum(np.linalg.norm(a, axis=2, keepdims=True), _TINY)


class SteeringCache:
    """Steering vectors of one head, remembered per (frequencies, grid, variant).

    The grid's vectors are the costly part of a localiser (one ``head.transfer`` of the
    whole grid); a tracker or a study calls the localiser for every frame or scene with
    the same head, grid and band, so they are computed once. Holds at most
    ``max_entries`` sets (least recently used dropped).
    """

    def __init__(self, head, max_entries: int = 8):
        self.head = head
        self.max_entries = int(max_entries)
        self._sets: OrderedDict = OrderedDict()

    def get(self, freqs_hz, directions: Directions, *, freefield: bool,
            normalisation: str) -> np.ndarray:
        """:func:`steering_vectors` of ``self.head``, from the cache where possible."""
        f = np.ascontiguousarray(freqs_hz, dtype=float)
        key = (f.tobytes(), directions.phi.tobytes(), directions.theta.tobytes(),
               bool(freefield), normalisation)
        if key in self._sets:
            self._sets.move_to_end(key)
            return self._sets[key]
        a = steering_vectors(self.head, f, directions, freefield=freefield,
                             normalisation=normalisation)
        self._sets[key] = a
        while len(self._sets) > self.max_entries:
            self._sets.popitem(last=False)
        return a
