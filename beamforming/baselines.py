"""Reference beamformers on the head: delay-and-sum and the free-field RLSFI design.

* ``das``: delay-and-sum matched to the head, ``w = conj(d) / ||d||^2``; distortionless
  and of the largest achievable white-noise gain, ``||d||^2`` (Cauchy-Schwarz).
* ``rlsfi_2d_freefield``: the 2-D RLSFI design computed from a free-field model of the
  same microphone positions (:class:`sim.head.FreeFieldArray`, no head) and applied to
  the head: the model mismatch that HRTF-based design removes (Barfuss et al., WASPAA
  2015). Its WNG bound holds for the free-field model, not on the head.
"""

from __future__ import annotations

import numpy as np

from beamforming.measures import look_transfer
from beamforming.registry import default_transfer, design_weights, method_params, register
from sim.head.freefield import FreeFieldArray

__all__ = ["das_weights", "free_field_model"]


def das_weights(d) -> np.ndarray:
    """Delay-and-sum weights ``conj(d) / ||d||^2``, shape (F, N), from ``d`` (F, N)."""
    d = np.asarray(d, dtype=complex)
    dd = np.sum(np.abs(d) ** 2, axis=1)
    if not np.all(dd > 0):
        raise ValueError("the look direction's transfer vector is zero at some frequency; "
                         "no distortionless beamformer exists there")
    return np.conj(d) / dd[:, None]


def free_field_model(head) -> FreeFieldArray:
    """The head's microphones without the head, at the head's default source distance."""
    return FreeFieldArray(np.asarray(head.mic_positions_m), getattr(head, "source_distance", None))


@register("das", description="delay-and-sum matched to the head, conj(d)/||d||^2 "
          "(largest WNG)", label="Delay-and-sum", colour="tab:green")
def _das(head, freqs_hz, look, *, transfer):
    return das_weights(look_transfer(head, freqs_hz, look))


_RLSFI_2D = method_params("rlsfi_2d")


@register("rlsfi_2d_freefield", description="2-D RLSFI designed in free field (no head) "
          "at the same microphone positions, applied to the head",
          label="RLSFI 2-D free-field design", colour="tab:orange")
def _rlsfi_2d_freefield(head, freqs_hz, look, *, transfer,
                        wng_db: float = _RLSFI_2D["wng_db"],
                        beamwidth_deg: float = _RLSFI_2D["beamwidth_deg"],
                        grid_step_deg: float = _RLSFI_2D["grid_step_deg"]):
    # The caller's transfer belongs to the head; the free-field design needs its own.
    ff = free_field_model(head)
    return design_weights("rlsfi_2d", ff, freqs_hz, look, transfer=default_transfer(ff),
                          wng_db=wng_db, beamwidth_deg=beamwidth_deg,
                          grid_step_deg=grid_step_deg)
