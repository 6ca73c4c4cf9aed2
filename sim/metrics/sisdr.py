"""Scale-invariant signal-to-distortion ratio (Le Roux et al. 2019), dB."""

from __future__ import annotations

import math

import numpy as np

from sim.metrics.signals import _check_same_length, as_signal

__all__ = ["SiSdrReference", "si_sdr"]


#: Samples per block of the float64 accumulation of float32 signals (512 kB per block).
_BLOCK = 1 << 16


def _blocks(a: np.ndarray):
    """``a`` in float64 blocks: views of a float64 array, block-sized copies otherwise."""
    for i in range(0, a.size, _BLOCK):
        yield a[i:i + _BLOCK].astype(np.float64, copy=False)


class SiSdrReference:
    """SI-SDR of many estimates against one reference (the reference statistics once).

    :meth:`score` equals :func:`si_sdr` to rounding and costs three sums per estimate,
    using ``<s_hat - mean(s_hat), s - mean(s)> = <s_hat, s> - mean(s) sum(s_hat)`` and
    ``||s_hat - mean||^2 = ||s_hat||^2 - T mean^2``, so neither signal is copied.

    float32 signals are accepted as they are: the sums are accumulated in float64
    over blocks, so a float32 input costs only its own rounding (float32 dot products
    over millions of samples would lose digits, and the residual energy is a
    difference of two such sums).

    Parameters
    ----------
    reference : array_like, shape (T,)
        Reference (target) signal, float64 or float32 (kept, not copied).
    """

    def __init__(self, reference):
        self._s = as_signal(reference, "reference", float32_ok=True)
        total = ss = 0.0
        for b in _blocks(self._s):
            total += float(b.sum())
            ss += float(np.dot(b, b))
        self._mean = total / self._s.size
        self._ss = ss - total * self._mean
        if self._s.min() == self._s.max() or self._ss <= 0.0:
            raise ValueError("reference is constant (zero after mean removal); "
                             "SI-SDR is undefined")

    def score(self, estimate, *, checked: bool = False) -> float:
        """SI-SDR in dB of ``estimate`` (shape (T,), same length as the reference).

        ``checked=True`` skips the input check for a signal that already passed
        :func:`sim.metrics.signals.as_signal` (a caller scoring it with several metrics).
        """
        e = estimate if checked else as_signal(estimate, "estimate", float32_ok=True)
        _check_same_length(self._s, e, ("reference", "estimate"))
        es = ee = se = 0.0
        for eb, sb in zip(_blocks(e), _blocks(self._s)):
            es += float(np.dot(eb, sb))
            ee += float(np.dot(eb, eb))
            se += float(eb.sum())
        es -= self._mean * se
        ee -= se * se / e.size
        alpha = es / self._ss
        num = alpha * alpha * self._ss
        den = ee - num
        if num == 0.0:
            return float("-inf")
        if den <= 0.0:
            return float("inf")
        return float(10.0 * math.log10(num / den))


def si_sdr(reference, estimate) -> float:
    """Scale-invariant signal-to-distortion ratio, dB.

    Le Roux, Wisdom, Erdogan & Hershey, "SDR -- half-baked or well done?",
    ICASSP 2019: after removing the mean of both signals,
    ``alpha = <s_hat, s> / ||s||^2``, ``e_target = alpha*s``,
    ``e_res = s_hat - e_target`` and
    ``SI-SDR = 10*log10(||e_target||^2 / ||e_res||^2)``.

    Parameters
    ----------
    reference : array_like, shape (T,)
        Reference (target) signal s.
    estimate : array_like, shape (T,)
        Estimate s_hat, same length and alignment as the reference.

    Returns
    -------
    float
        SI-SDR in dB; ``+inf`` if the estimate is an exact scaled copy of the
        reference, ``-inf`` if it is orthogonal to it (or constant).

    Raises
    ------
    ValueError
        Non-1-D, empty, complex or non-finite input; different lengths (no
        implicit truncation: a sample misalignment changes SI-SDR); a reference
        that is constant (zero after mean removal).
    """
    s = as_signal(reference, "reference")
    s_hat = as_signal(estimate, "estimate")
    _check_same_length(s, s_hat, ("reference", "estimate"))
    s = s - s.mean()
    s_hat = s_hat - s_hat.mean()
    ss = float(np.dot(s, s))
    if ss == 0.0:
        raise ValueError("reference is constant (zero after mean removal); SI-SDR is undefined")
    alpha = float(np.dot(s_hat, s)) / ss
    target = alpha * s
    residual = s_hat - target
    num = float(np.dot(target, target))
    den = float(np.dot(residual, residual))
    if num == 0.0:          # orthogonal (or zero) estimate: no target component
        return float("-inf")
    if den == 0.0:          # exact scaled copy
        return float("inf")
    return float(10 * np.log10(num / den))
