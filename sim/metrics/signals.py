"""Input checks shared by the metrics: 1-D real finite signals of equal length."""

from __future__ import annotations

import numpy as np

__all__ = ["as_signal", "_check_same_length"]


def as_signal(x, name: str, *, float32_ok: bool = False) -> np.ndarray:
    """``x`` as a checked 1-D real finite signal, without a copy where possible.

    Parameters
    ----------
    x : array_like, shape (T,)
        Samples.
    name : str
        What the signal is, for the error message (e.g. ``"reference"``).
    float32_ok : bool, optional
        Keep a float32 array as it is (for a metric computed in float32) instead of
        converting it to float64. A float64 array is never copied.

    Returns
    -------
    ndarray, shape (T,), float64 (or float32 where ``float32_ok``)

    Raises
    ------
    ValueError
        Not 1-D, empty, complex, or containing NaN or Inf.
    """
    a = np.asarray(x)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D signal, got shape {a.shape}")
    if a.size == 0:
        raise ValueError(f"{name} is empty")
    if np.iscomplexobj(a):
        raise ValueError(f"{name} must be real-valued")
    if not (float32_ok and a.dtype == np.float32):
        a = a.astype(np.float64, copy=False)
    # A finite sum proves every sample finite (NaN and Inf propagate through a sum;
    # a sum of finite samples overflows only for absurd magnitudes, then the exact
    # test decides). One pass over the signal, no temporary array.
    with np.errstate(over="ignore", invalid="ignore"):
        total = a.sum()
    if not np.isfinite(total) and not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or Inf")
    return a


def _check_same_length(a: np.ndarray, b: np.ndarray, names: tuple[str, str]) -> None:
    if a.shape != b.shape:
        raise ValueError(
            f"{names[0]} and {names[1]} must have the same length, got "
            f"{a.size} and {b.size} samples (align/trim them first)"
        )
