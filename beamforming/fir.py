"""FIR filters from frequency-domain beamformer weights, and their effective weights.

``fir_filters`` turns weights sampled at ``np.fft.rfftfreq(L, 1/fs)`` into real causal
FIR filters of length L (frequency sampling): the weights are multiplied by a modelling
delay ``exp(-1j 2 pi f D / fs)`` (default ``D = L/2`` samples, so that the mostly
non-causal, roughly symmetric impulse responses of the ideal weights fit into
``0 .. L-1``), inverse-real-FFT'd, and optionally windowed.

``fir_response`` evaluates what the FIR filters actually do at *any* frequencies (their
DTFT) with the modelling delay removed, giving effective weights (F, N) comparable with
the ideal ones. Between the design frequencies they differ from the ideal weights
(time aliasing of the ideal responses, window); evaluating WNG, DI and beampatterns on
a denser grid (e.g. 4x) quantifies that deviation.

Notes
-----
The imaginary parts of the weights at DC and at Nyquist (L even) cannot be realised by
a real filter and are dropped by the inverse real FFT (with ``D = L/2`` and ``L`` a
multiple of 4 the delay factor is real there).

Window: none by default (rectangular, ``window=None``). The ideal responses decay well
within L/2 samples of the modelling delay, so truncating them costs little and a strong
taper (Hann) only smooths the frequency response, which moves the WNG further from its
bound between the design frequencies; light Tukey tapers (alpha <= 0.25) are
equivalent to none (measured WNG shortfalls: docs/measurements.md, *Beamformer
design*). ``window`` accepts any :func:`scipy.signal.get_window` specification,
applied centred on the modelling delay.
"""

from __future__ import annotations

import numpy as np

from sim.checks import check_freqs, sampling_rate

__all__ = ["fir_filters", "fir_response", "fir_freqs"]


def fir_freqs(length: int, fs: float) -> np.ndarray:
    """Design frequencies of a length-``length`` FIR: ``np.fft.rfftfreq(length, 1/fs)`` (Hz)."""
    return np.fft.rfftfreq(_check_length(length), 1.0 / sampling_rate(fs))


def _check_length(length) -> int:
    if int(length) != length or length < 2:
        raise ValueError(f"FIR length must be an integer >= 2, got {length}")
    return int(length)


def _default_delay(length, delay):
    if delay is None:
        return length / 2.0
    delay = float(delay)
    if not np.isfinite(delay) or delay < 0 or delay > length - 1:
        raise ValueError(f"delay must lie in [0, L-1] = [0, {length - 1}] samples, got {delay}")
    return delay


def fir_filters(weights, fs: float, length: int = 1024, delay: float | None = None,
                window=None) -> np.ndarray:
    """Real causal FIR filters realising frequency-domain weights.

    Parameters
    ----------
    weights : array_like, complex, shape (L/2 + 1, N)
        Weights at exactly ``np.fft.rfftfreq(length, 1/fs)`` (0 .. fs/2 Hz), e.g. an
        :class:`~beamforming.rlsfi.RLSFIDesign`'s ``weights`` designed at
        :func:`fir_freqs` ``(length, fs)``.
    fs : float
        Sampling rate, Hz.
    length : int
        Filter length L in samples (default 1024).
    delay : float, optional
        Modelling delay in samples (default ``L/2``, i.e. 32 ms at 16 kHz for L = 1024).
        The beamformer output is delayed by this much.
    window : str, tuple or None
        Window applied to the impulse responses, centred on the delay; ``None``
        (default, rectangular; as good as a mild Tukey taper, better than Hann, see
        the module notes) or any
        :func:`scipy.signal.get_window` spec such as ``("tukey", 0.25)`` or ``"hann"``.

    Returns
    -------
    ndarray, float, shape (N, L)
        One filter per microphone; output ``y = sum_n h_n * x_n``.
    """
    L = _check_length(length)
    fs = sampling_rate(fs)
    w = np.asarray(weights)
    nf = L // 2 + 1
    if w.ndim != 2 or w.shape[0] != nf:
        raise ValueError(
            f"weights must have shape (L/2+1, N) = ({nf}, N) for L = {L}, i.e. be given "
            f"at exactly np.fft.rfftfreq({L}, 1/{fs:g}) (0 .. {fs / 2:g} Hz in steps of "
            f"{fs / L:g} Hz); got shape {w.shape}")
    D = _default_delay(L, delay)
    f = fir_freqs(L, fs)
    shifted = w * np.exp(-2j * np.pi * f * D / fs)[:, None]
    h = np.fft.irfft(shifted, n=L, axis=0).T                      # (N, L)
    if window is not None:
        h = h * _centred_window(window, L, D)[None, :]
    return np.ascontiguousarray(h)


def _centred_window(window, L, D):
    from scipy.signal import get_window

    # a symmetric window of length 2*min(D, L-1-D)+1 centred on D, zero outside
    half = int(np.floor(min(D, L - 1 - D)))
    win = get_window(window, 2 * half + 1, fftbins=False)
    out = np.zeros(L)
    start = int(round(D)) - half
    out[max(start, 0):start + 2 * half + 1] = win[max(-start, 0):][:L - max(start, 0)]
    return out


def fir_response(filters, freqs_hz, fs: float, delay: float | None = None) -> np.ndarray:
    """Effective weights of FIR filters at arbitrary frequencies.

    ``w_eff[f, n] = exp(+1j 2 pi f D / fs) * sum_l h[n, l] exp(-1j 2 pi f l / fs)``: the
    filters' DTFT with the modelling delay ``D`` removed.

    Parameters
    ----------
    filters : array_like, float, shape (N, L)
    freqs_hz : array_like, shape (F,)
        Evaluation frequencies in Hz (any, e.g. a grid 4x denser than the design's).
    fs : float
        Sampling rate, Hz.
    delay : float, optional
        The modelling delay used in :func:`fir_filters`, samples (default ``L/2``).

    Returns
    -------
    ndarray, complex, shape (F, N)
    """
    h = np.asarray(filters, dtype=float)
    if h.ndim != 2:
        raise ValueError(f"filters must have shape (N, L), got {h.shape}")
    L = h.shape[1]
    fs = sampling_rate(fs)
    f = check_freqs(freqs_hz)
    D = _default_delay(L, delay)
    phase = np.exp(-2j * np.pi * np.outer(f / fs, np.arange(L) - D))   # (F, L)
    return phase @ h.T
