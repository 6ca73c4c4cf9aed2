"""Frequency-weighted segmental SNR (Hu & Loizou 2008, eq. (8)), a faithful,
vectorised transcription of Loizou's reference MATLAB code ``comp_fwseg.m``.

All signals are 1-D real arrays of samples (wav-like, ``|x| <= 1``, see *Scale*
below); sampling rates are in Hz; scores in dB are plain floats.

What is computed
----------------
:func:`fwsegsnr` (verified line by line against the public copy of
``comp_fwseg.m``, Loizou 2006, rev. 10/09/2006, e.g. GitHub
MaryamHoss/UBESD/comp_fwseg.m, and cross-read against the pysepm port
``pysepm/qualityMeasures.py::fwSNRseg``, schmiph2/pysepm):

1. Both signals are truncated to ``len = min(T1, T2)`` and MATLAB ``eps``
   (2.2204e-16) is added to every sample of both (``data(1:len)+eps``).
   Different lengths are therefore *not* an error: trailing samples of the
   longer signal are ignored. Only here the code is departed from: a frame with
   no sample above :data:`ROUNDING_FLOOR` times the signal's peak is taken as
   exact silence, eps alone (see *Rounding floor* below).
2. ``winlength = round(30*fs/1000)`` (MATLAB round, halves away from zero),
   ``skiprate = floor(winlength/4)``, ``max_freq = fs/2``, 25 bands,
   ``n_fft = 2^nextpow2(2*winlength)``, ``n_fftby2 = n_fft/2``, ``gamma = 0.2``.
3. Gaussian critical-band filters, for j = 0..n_fftby2-1,
   ``exp(-11*((j - floor(f0))/bw)^2 + log(70) - log(bandwidth_i))`` with
   ``f0 = cent_freq_i/max_freq*n_fftby2`` and ``bw = bandwidth_i/max_freq*n_fftby2``,
   set to 0 where not above ``exp(-30/(2*2.303))``. The band table ends at
   3597.63 Hz (+346 Hz), whatever ``fs``.
4. ``num_frames = len/skiprate - winlength/skiprate`` (floating point), and
   ``for frame = 1:num_frames`` runs ``floor(num_frames)`` frames starting at
   samples ``0, skiprate, 2*skiprate, ...``. This is one frame fewer than
   the complete frames available: the last complete frame is never used.
5. Window ``0.5*(1 - cos(2*pi*(1:winlength)/(winlength+1)))`` (a Hann window
   without zero end points). Per frame: *magnitude* spectra
   ``abs(fft(frame.*window, n_fft))``, each divided by its sum over the
   bins 0..n_fftby2-1 (DC up to but excluding Nyquist) -- unit area.
6. Band energies ``X_j = sum_k spec(k)*crit_filter(j,k)`` (of magnitudes,
   not powers); ``error_j = max((X_j - Xhat_j)^2, eps)``;
   ``W_j = X_j^0.2``; ``SNR_j = 10*log10(X_j^2/error_j)``.
7. Frame value ``sum_j W_j*SNR_j / sum_j W_j``, then clamped to [-10, 35] dB
   **per frame, after the weighted average** (``min(max(fwSNR,-10),35)``);
   individual bands are not clamped. MATLAB's ``max`` ignores NaN, so a NaN
   frame becomes -10; this is reproduced. Result: the plain mean over frames.

Low sampling rates: the band table is fixed, so for fs below about 6.75 kHz
the top filters lie wholly above Nyquist and are all-zero; their energy is
0, ``W*SNR = 0*(-Inf) = NaN``, and MATLAB's NaN-ignoring ``max`` maps every
frame to -10 dB. This is reproduced (with a ``RuntimeWarning``): use
fs >= 8 kHz.

The articulation-index weight table ``W`` and the 13-band option
(``USE_25=0``) present in the MATLAB file are dead code there and are not
used here.

Paper versus code. Eq. (8) of Hu & Loizou writes
``(10/M) sum_m [sum_j W(j,m) log10(|X(j,m)|^2/(|X(j,m)|-|Xhat(j,m)|)^2)]
/ sum_j W(j,m)`` with ``W = |X|^gamma``, ``gamma = 0.2``, K = 25 bands and
spectra normalised to unit area. The code adds what the equation does not
show: the ``eps`` added to the signals, the ``eps`` floor on the squared
error (so a band that matches exactly contributes ``10*log10(X^2/eps)``,
some 100 dB, before the frame clamp), the [-10, 35] dB clamp applied to each
frame's weighted value, and the frame count of step 4. The code (not the
printed equation) is followed throughout. (The paper text could not be
retrieved here; the equation is quoted from its commonly cited form.)

Consequences of the definition (tested in ``tests/test_metrics.py``):

* Gain invariance: the per-frame unit-area normalisation makes the score
  independent of the overall gain of either signal, as long as the signal
  is far above the added ``eps`` (true for wav-scaled signals).
* Polarity: magnitude spectra are insensitive to sign, so ``-reference``
  scores the ceiling, 35 dB, not the floor.
* Silence: a silent processed signal is ``eps`` everywhere, i.e. a DC
  offset; its normalised spectrum is the window's main lobe near DC. Bands
  away from DC then see ``Xhat ~ 0`` and ``SNR_j ~ 0 dB``; the two or three
  lowest bands are strongly negative but carry little weight, so a silent
  output scores slightly *below 0 dB* (about -0.5 to -1 dB for speech-like
  references), not the -10 dB floor; a DC-offset output scores the same.
* No VAD: frames in which the reference is silent are scored like any
  other. Their "clean spectrum" is the eps-DC window spectrum, so any
  processed residual there (noise, bleed) typically drives the frame to the
  -10 dB floor, while an equally silent processed frame scores 35 dB.
  Silent stretches in the reference therefore weigh heavily on the mean.
* Scale: adding ``eps`` is not scale-free; inputs far below wav scale
  (``|x| ~ 1e-13``) would be affected by the offset. Integer PCM is not
  rescaled here (MATLAB's wavread would scale it to [-1, 1]).

Rounding floor. comp_fwseg.m reads wav files, whose digital silence is exactly 0,
so a silent frame is ``eps`` everywhere. A simulated signal is not: where its
exact value is 0 (the reference image before the direct sound arrives), an FFT
convolution leaves rounding noise of about ``eps`` times its peak, as large as
the added ``eps`` itself. Such a frame's normalised spectrum is then shaped by
that noise, and its SNR moves by several dB with the BLAS kernel or the FFT
library (measured on the quick study: frames at 3e-16 of the peak, their SNR
7.0 dB under OpenBLAS's Haswell kernel, 2.3 dB under SandyBridge, 4.4e-3 dB on
the score). So a frame none of whose samples exceeds ``ROUNDING_FLOOR *
max|x|`` (the peak over the scored samples) counts as the silence it stands for.
On the study's signals such noise lies at 1e-16 of the peak and the quietest
frames with real content at 1e-11, and ``ROUNDING_FLOOR = 1e-13`` sits between
them; a frame with any real content is not touched, and for wav input (whose
nonzero samples are at least 2^-15 of full scale for 16 bits) nothing is, so the
score is comp_fwseg.m's.

Implementation: frames are processed in blocks of 512 (one real FFT per
block, one matrix product for the 25 band filters and the spectrum's area),
without per-frame Python loops; see :class:`FwSegSnrReference` to reuse the
reference analysis, or to compute in float32.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import scipy.fft

from sim.checks import sampling_rate
from sim.metrics.signals import as_signal

__all__ = ["FWSEG_MIN_DB", "FWSEG_MAX_DB", "ROUNDING_FLOOR", "FwSegSnrReference",
           "fwsegsnr", "fwsegsnr_frames", "fwsegsnr_params"]

#: Per-frame clamp of the reference implementation, dB.
FWSEG_MIN_DB = -10.0
FWSEG_MAX_DB = 35.0

#: MATLAB's ``eps`` (= np.finfo(float).eps = 2.2204e-16).
_EPS = float(np.finfo(np.float64).eps)

#: A frame with no sample above this fraction of the signal's peak magnitude holds
#: only the rounding noise of float arithmetic where the exact value is 0, and is
#: scored as exact silence (module docstring, *Rounding floor*). Measured on the
#: quick study's 2016 scores: that noise at 1e-16 of the peak, the quietest frame
#: with real content at 1e-11.
ROUNDING_FLOOR = 1e-13

#: Critical-band centre frequencies (Hz) of comp_fwseg.m (Pellom & Hansen tables).
_CENT_FREQ = np.array([
    50.0000, 120.000, 190.000, 260.000, 330.000, 400.000, 470.000, 540.000,
    617.372, 703.378, 798.717, 904.128, 1020.38, 1148.30, 1288.72, 1442.54,
    1610.70, 1794.16, 1993.93, 2211.08, 2446.71, 2701.97, 2978.04, 3276.17,
    3597.63,
])
#: Critical-band bandwidths (Hz) of comp_fwseg.m.
_BANDWIDTH = np.array([
    70.0000, 70.0000, 70.0000, 70.0000, 70.0000, 70.0000, 70.0000, 77.3724,
    86.0056, 95.3398, 105.411, 116.256, 127.914, 140.423, 153.823, 168.154,
    183.457, 199.776, 217.153, 235.631, 255.255, 276.072, 298.126, 321.465,
    346.136,
])
_GAMMA = 0.2
#: Frames per FFT block in the vectorised code (2 MB of float32 / 4 MB of float64
#: spectra stay in the CPU caches; 2048-frame blocks were measured 1.3x slower).
_CHUNK_FRAMES = 512
#: The arithmetic precisions :class:`FwSegSnrReference` offers.
_DTYPES = (np.dtype(np.float64), np.dtype(np.float32))


def _matlab_round(x: float) -> int:
    """MATLAB ``round``: halves away from zero (Python's round() goes to even)."""
    f = math.floor(x)
    return int(f + 1) if x - f >= 0.5 else int(f)


# ----------------------------------------------------------------------------
# fwSegSNR
# ----------------------------------------------------------------------------
def fwsegsnr_params(fs: float) -> dict:
    """Analysis parameters of comp_fwseg.m at sampling rate ``fs``.

    Parameters
    ----------
    fs : float
        Sampling rate, Hz (> 0).

    Returns
    -------
    dict
        ``winlength`` (samples), ``skiprate`` (samples), ``n_fft``, ``n_fftby2``,
        ``max_freq`` (Hz), ``window`` (winlength,), ``crit_filter`` (25, n_fftby2),
        ``n_active_bins`` (bins 0..n_active_bins-1 hold every non-zero filter tap).
        At 16 kHz: winlength 480, skiprate 120, n_fft 1024; at 8 kHz: 240, 60, 512.
    """
    fs = sampling_rate(fs)
    winlength = _matlab_round(30 * fs / 1000)           # round(30*sample_rate/1000)
    skiprate = int(math.floor(winlength / 4))           # floor(winlength/4)
    if skiprate < 1:
        raise ValueError(f"fs = {fs} Hz is too low for a 30 ms analysis window")
    max_freq = fs / 2
    n_fft = 1 << (2 * winlength - 1).bit_length()       # 2^nextpow2(2*winlength)
    n_fftby2 = n_fft // 2
    bw_min = _BANDWIDTH[0]
    min_factor = math.exp(-30.0 / (2.0 * 2.303))        # -30 dB point of the filter
    j = np.arange(n_fftby2, dtype=np.float64)
    crit = np.empty((_CENT_FREQ.size, n_fftby2))
    for i in range(_CENT_FREQ.size):                    # 25 rows, built once
        f0 = (_CENT_FREQ[i] / max_freq) * n_fftby2
        bw = (_BANDWIDTH[i] / max_freq) * n_fftby2
        norm_factor = math.log(bw_min) - math.log(_BANDWIDTH[i])
        row = np.exp(-11 * (((j - math.floor(f0)) / bw) ** 2) + norm_factor)
        crit[i] = row * (row > min_factor)
    window = 0.5 * (1 - np.cos(2 * np.pi * np.arange(1, winlength + 1) / (winlength + 1)))
    nonzero = np.flatnonzero(crit.any(axis=0))
    n_active = int(nonzero[-1]) + 1 if nonzero.size else 1
    return dict(winlength=winlength, skiprate=skiprate, n_fft=n_fft, n_fftby2=n_fftby2,
                max_freq=max_freq, window=window, crit_filter=crit, n_active_bins=n_active)


def _num_frames(length: int, winlength: int, skiprate: int) -> int:
    # MATLAB: num_frames = clean_length/skiprate-(winlength/skiprate);
    #         for frame_count = 1:num_frames   (colon -> floor of a non-integer end)
    # The float expression is evaluated exactly as MATLAB does (IEEE double).
    nf = length / skiprate - (winlength / skiprate)
    return max(int(math.floor(nf)), 0)


def _filter_bank(p: dict, dtype) -> tuple[np.ndarray, np.ndarray]:
    """The analysis window (winlength,) in ``dtype`` and the band matrix (n_fftby2, 26),
    float64.

    Columns 0..24 are the critical-band filters, column 25 is all ones: one matrix
    product gives the 25 band sums and the spectrum's area (bins 0..n_fftby2-1).
    """
    bank = np.zeros((p["n_fftby2"], _CENT_FREQ.size + 1))
    bank[:, :-1] = p["crit_filter"].T
    bank[:, -1] = 1.0
    return p["window"].astype(dtype), bank


def _band_energies(x: np.ndarray, n_frames: int, p: dict,
                   bank: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Normalised critical-band energies, shape (n_frames, 25), float64, of ``x + eps``.

    The spectra are computed in the dtype of the window (:func:`_filter_bank`), the
    band sums in float64. MATLAB's eps is added frame by frame, block by block, so the
    signal is never copied whole; a frame with no sample above :data:`ROUNDING_FLOOR`
    times the peak of ``x`` is taken as exact silence (eps alone).
    """
    win, skip = p["winlength"], p["skiprate"]
    n_fft, half = p["n_fft"], p["n_fftby2"]
    window, matrix = bank
    dtype = window.dtype
    eps = dtype.type(_EPS)
    floor = ROUNDING_FLOOR * float(np.max(np.abs(x[:(n_frames - 1) * skip + win])))
    out = np.empty((n_frames, matrix.shape[1] - 1))
    for s in range(0, n_frames, _CHUNK_FRAMES):         # blocks bound memory (and fit caches)
        e = min(s + _CHUNK_FRAMES, n_frames)
        frames = np.lib.stride_tricks.sliding_window_view(
            x[s * skip:(e - 1) * skip + win], win)[::skip]
        silent = np.abs(frames).max(axis=1) <= floor
        frames = np.add(frames, eps, dtype=dtype)
        frames[silent] = eps                            # nothing but rounding: silence
        spec = np.abs(scipy.fft.rfft(frames * window, n=n_fft, axis=1, workers=1)[:, :half])
        # MATLAB divides the spectrum by its area (bins 1..n_fftby2) and then
        # filters; dividing the 25 band sums instead is the same up to rounding.
        # The product is float64 whatever the spectra: a float32 sgemm rounds by the
        # BLAS kernel at 1e-7, which decides a band whose reference and processed
        # energies agree to 1e-7 (one such frame of the quick study moved by 0.5 dB
        # between OpenBLAS's Haswell and SandyBridge kernels, its score by 2.6e-4 dB).
        band = spec.astype(np.float64, copy=False) @ matrix
        out[s:e] = band[:, :-1] / band[:, -1:]
    return out


def _frame_values(clean_e: np.ndarray, clean_e2: np.ndarray, w: np.ndarray,
                  w_sum: np.ndarray, proc_e: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        error = np.maximum((clean_e - proc_e) ** 2, _EPS)
        snr_log = 10 * np.log10(clean_e2 / error)
        fw = np.sum(w * snr_log, axis=1) / w_sum
    # MATLAB's max/min ignore NaN: min(max(NaN,-10),35) = -10.  np.fmax/np.fmin
    # have exactly these semantics (a NaN frame arises only if a band filter
    # sees no energy at all, e.g. bands above Nyquist for fs < ~7.9 kHz).
    return np.fmin(np.fmax(fw, FWSEG_MIN_DB), FWSEG_MAX_DB)


class FwSegSnrReference:
    """Reference-side precomputation for fwSegSNR against many processed signals.

    The clean critical-band energies (and their weights ``W = E**0.2``) are
    computed once; :meth:`score` then costs one STFT of the processed signal.

    Parameters
    ----------
    reference : array_like, shape (T,)
        Clean reference signal (samples).
    fs : float
        Sampling rate, Hz.
    dtype : {numpy.float64, numpy.float32}, optional
        Precision of the STFT (the band sums and the per-frame SNRs are always
        float64). float64 (default) is the faithful transcription of comp_fwseg.m;
        float32 halves the spectra's memory traffic and was measured 1.7x faster
        (median of 15 interleaved scores of a 15 s signal, a loaded 2-core machine);
        its error on the study's signals is measured in ``docs/measurements.md``.

    Attributes
    ----------
    fs : float
    n_samples : int
        Length T of the reference.
    params : dict
        See :func:`fwsegsnr_params`.
    dtype : numpy.dtype
    band_energies : ndarray, shape (n_frames, 25)
        Unit-area-normalised clean critical-band energies per frame.

    Examples
    --------
    >>> ref = FwSegSnrReference(clean, 16000)          # doctest: +SKIP
    >>> scores = [ref.score(y) for y in processed_list]  # doctest: +SKIP
    """

    def __init__(self, reference, fs, *, dtype=np.float64):
        self.fs = sampling_rate(fs)
        self.dtype = np.dtype(dtype)
        if self.dtype not in _DTYPES:
            raise ValueError(f"dtype must be float64 or float32, got {self.dtype}")
        ref = as_signal(reference, "reference", float32_ok=True)
        self.params = fwsegsnr_params(self.fs)
        dead = np.flatnonzero(~self.params["crit_filter"].any(axis=1))
        if dead.size:
            warnings.warn(
                f"fwSegSNR at fs = {self.fs:g} Hz: critical band(s) "
                f"{', '.join(str(int(i) + 1) for i in dead)} lie above Nyquist; as in "
                "comp_fwseg.m every frame is then NaN, which MATLAB's max() turns "
                "into -10 dB, so the score is -10 dB whatever the input",
                RuntimeWarning, stacklevel=3,
            )
        self._bank = _filter_bank(self.params, self.dtype)
        self.n_samples = ref.size
        n_frames = _num_frames(ref.size, self.params["winlength"], self.params["skiprate"])
        self._check_frames(n_frames, ref.size)
        self.band_energies = _band_energies(ref, n_frames, self.params, self._bank)
        self._e2 = self.band_energies ** 2
        self._w = self.band_energies ** _GAMMA
        self._w_sum = self._w.sum(axis=1)

    def _check_frames(self, n_frames: int, length: int) -> None:
        if n_frames < 1:
            p = self.params
            need = p["winlength"] + p["skiprate"]
            raise ValueError(
                f"signals of {length} samples are too short for fwSegSNR at "
                f"fs = {self.fs:g} Hz: at least {need} samples (one 30 ms frame "
                f"plus one hop) are needed"
            )

    def score_frames(self, processed, *, checked: bool = False) -> np.ndarray:
        """Per-frame fwSegSNR of ``processed``, dB, shape (n_frames,), in [-10, 35].

        ``processed`` and the reference are truncated to their common length
        (as ``comp_fwseg.m`` does), which only drops trailing frames.
        ``checked=True`` skips the input check for a signal that already passed
        :func:`sim.metrics.signals.as_signal` (a caller scoring it with several metrics).
        """
        proc = processed if checked else as_signal(processed, "processed", float32_ok=True)
        length = min(proc.size, self.n_samples)
        p = self.params
        n_frames = _num_frames(length, p["winlength"], p["skiprate"])
        self._check_frames(n_frames, length)
        proc_e = _band_energies(proc, n_frames, p, self._bank)
        return _frame_values(self.band_energies[:n_frames], self._e2[:n_frames],
                             self._w[:n_frames], self._w_sum[:n_frames], proc_e)

    def score(self, processed, *, checked: bool = False) -> float:
        """fwSegSNR of ``processed`` against this reference, dB (mean over frames);
        ``checked`` as in :meth:`score_frames`."""
        return float(np.mean(self.score_frames(processed, checked=checked)))


def fwsegsnr_frames(reference, processed, fs) -> np.ndarray:
    """Per-frame frequency-weighted segmental SNR, dB.

    Parameters
    ----------
    reference, processed : array_like, shape (T1,), (T2,)
        Clean reference and processed signals (samples); truncated to
        ``min(T1, T2)``.
    fs : float
        Sampling rate, Hz.

    Returns
    -------
    ndarray, shape (n_frames,)
        Frame values clamped to [-10, 35] dB; ``n_frames`` as in :func:`fwsegsnr`.
        Frame ``m`` covers samples ``[m*skiprate, m*skiprate + winlength)``.
    """
    return FwSegSnrReference(reference, fs).score_frames(processed)


def fwsegsnr(reference, processed, fs) -> float:
    """Frequency-weighted segmental SNR (fwSegSNR), dB.

    Hu & Loizou, "Evaluation of objective quality measures for speech
    enhancement", IEEE TASLP 16(1), 2008, eq. (8), computed exactly as Loizou's
    reference MATLAB code ``comp_fwseg.m`` (book "Speech Enhancement: Theory and
    Practice", 2007/2013 CD; critical-band routines by Pellom & Hansen).
    Higher is better; identical signals give 35 dB.

    Parameters
    ----------
    reference : array_like, shape (T1,)
        Clean reference signal, samples (wav-like scale, ``|x| <= 1``, see Notes).
    processed : array_like, shape (T2,)
        Processed (enhanced/degraded) signal, samples, time-aligned with the
        reference.
    fs : float
        Sampling rate, Hz (> 0). The reference code is defined for any rate.

    Returns
    -------
    float
        Mean over frames of the clamped per-frame fwSegSNR, dB, in [-10, 35].

    Raises
    ------
    ValueError
        Non-1-D, empty, complex or non-finite input; ``fs <= 0``; fewer than
        ``winlength + skiprate`` common samples (no complete frame).

    Notes
    -----
    What is computed, step by step against ``comp_fwseg.m``, where the code departs
    from the printed equation, and the consequences of the definition: see the
    module docstring (:mod:`sim.metrics.fwseg`).
    """
    return FwSegSnrReference(reference, fs).score(processed)
