"""Scoring through the linear shortcut: effective responses, rendering, metrics.

Everything between a dry source signal and a scored signal is linear and
time-invariant. For a source with RIR ``r`` (N, T) and a beamformer with FIR filters
``h`` (N, L), the *effective response* ``e = sum_n r_n * h_n`` (length T + L - 1) is a
single channel; the source's contribution to the beamformer output is ``s * e``: one
convolution (:func:`scipy.signal.oaconvolve`) of the dry signal per (source, design)
instead of N convolutions plus N filterings per scene. :func:`naive_output` is the
direct 12-channel way (for the equivalence test and the benchmark).

All signals are truncated to the length of the dry signals (the first ``len(dry)``
samples of every convolution), so reference and processed signals are aligned sample
by sample (the beamformer's modelling delay, ``L/2``, is common to both).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.fft import next_fast_len
from scipy.signal import oaconvolve

from sim.head.base import frontmost_mic
from sim.metrics import FwSegSnrReference, SiSdrReference, pesq_wb, stoi
from sim.evaluate.plan import DEFAULT_METRICS, KNOWN_METRICS, column

__all__ = ["effective_response", "render", "naive_output", "TargetScorer", "evaluate_scene"]


def effective_response(rir: np.ndarray, fir: np.ndarray) -> np.ndarray:
    """Single-channel response ``sum_n rir_n * fir_n`` of a source through a beamformer.

    Parameters
    ----------
    rir : ndarray, shape (N, T)
        Room impulse responses from one source position to the N microphones.
    fir : ndarray, shape (N, L)
        Beamformer FIR filters.

    Returns
    -------
    ndarray, shape (T + L - 1,)
        Exact (FFT of the full linear-convolution length, no wrap-around).
    """
    r = np.atleast_2d(np.asarray(rir, dtype=float))
    h = np.atleast_2d(np.asarray(fir, dtype=float))
    if r.shape[0] != h.shape[0]:
        raise ValueError(f"RIR has {r.shape[0]} channels but the beamformer {h.shape[0]}")
    n = r.shape[1] + h.shape[1] - 1
    nfft = next_fast_len(int(n), real=True)
    spec = np.einsum("nk,nk->k", np.fft.rfft(r, nfft, axis=1), np.fft.rfft(h, nfft, axis=1))
    return np.fft.irfft(spec, nfft)[:n]


def render(dry: np.ndarray, response: np.ndarray, n_samples: int | None = None) -> np.ndarray:
    """``dry * response`` (linear convolution) truncated to ``n_samples`` (default len(dry))."""
    n = len(dry) if n_samples is None else int(n_samples)
    return oaconvolve(np.asarray(dry, float), np.asarray(response, float))[:n]


def naive_output(dry: Mapping[str, np.ndarray], rirs: Mapping[str, np.ndarray],
                 fir: np.ndarray | None, n_samples: int | None = None) -> dict[str, np.ndarray]:
    """The direct way: N-channel source images, then the filter-and-sum beamformer.

    For each source, convolve its dry signal with each of the N RIR channels (the
    microphone signals), then filter each channel with its FIR filter and sum
    (``fir=None``: return the N-channel images). Used to check the linear shortcut.
    """
    out = {}
    for name, s in dry.items():
        r = np.asarray(rirs[name], float)
        n = len(s) if n_samples is None else int(n_samples)
        mics = np.stack([oaconvolve(s, r[k])[:n] for k in range(r.shape[0])])
        if fir is None:
            out[name] = mics
        else:
            out[name] = sum(oaconvolve(mics[k], fir[k])[:n] for k in range(mics.shape[0]))
    return out


class TargetScorer:
    """All metrics of many processed signals against one target reference.

    The fwSegSNR reference analysis and the SI-SDR reference statistics are computed
    once (:class:`sim.metrics.FwSegSnrReference`, :class:`sim.metrics.SiSdrReference`);
    :meth:`score` then costs one STFT (fwSegSNR) and two dot products (SI-SDR) per
    processed signal.
    """

    def __init__(self, reference: np.ndarray, fs: float, metrics: Sequence[str] = DEFAULT_METRICS):

        self.reference = np.asarray(reference, dtype=float)
        self.fs = float(fs)
        self.metrics = tuple(metrics)
        unknown = set(self.metrics) - set(KNOWN_METRICS)
        if unknown:
            raise ValueError(f"unknown metrics {sorted(unknown)}; known: {KNOWN_METRICS}")
        if "fwsegsnr" in self.metrics:
            self._fw = FwSegSnrReference(self.reference, self.fs)
        if "si_sdr" in self.metrics:
            self._si = SiSdrReference(self.reference)

    def si_sdr(self, estimate: np.ndarray) -> float:
        """SI-SDR of ``estimate`` against the target reference, dB."""
        return self._si.score(estimate)

    def score(self, processed: np.ndarray) -> dict[str, float]:
        """``{metric: value}`` for one processed signal (same length as the reference)."""

        out = {}
        for m in self.metrics:
            if m == "fwsegsnr":
                out[m] = self._fw.score(processed)
            elif m == "si_sdr":
                out[m] = self.si_sdr(processed)
            elif m == "pesq":
                out[m] = pesq_wb(self.reference, processed, self.fs)
            elif m == "stoi":
                out[m] = stoi(self.reference, processed, self.fs)
        return out


# =====================================================================================
# beamformer designs


def evaluate_scene(head, room, designs: Mapping[str, Any], sources: Mapping[str, Any],
                   dry: Mapping[str, np.ndarray], fs: float,
                   metrics: Sequence[str] = DEFAULT_METRICS, *, target: str = "target",
                   rirs: Mapping[str, np.ndarray] | None = None, ref_mic: int | None = None,
                   n_samples: int | None = None) -> dict[str, float]:
    """Metrics of one scene with any number of interferers at arbitrary positions.

    Parameters
    ----------
    head : HeadModel
    room : HeadRoom or None
        Used for ``room.rir(position)`` of sources without an entry in ``rirs``.
    designs : mapping
        ``{channel: DesignResult | (N, L) FIR array}`` (a channel is a method name),
        e.g. ``{"rlsfi_2d": d}``.
    sources : mapping
        ``{source_name: room position (3,)}``; ``target`` names the target source,
        every other source is an interferer.
    dry : mapping
        ``{source_name: 1-D dry signal}`` (levels as they are to be mixed).
    fs : float
    metrics : sequence of {"fwsegsnr", "si_sdr", "pesq", "stoi"}
    rirs : mapping, optional
        Precomputed ``{source_name: (N, T)}``.
    ref_mic : int, optional
        Input microphone (default :func:`frontmost_mic`).
    n_samples : int, optional
        Signal length (default: the shortest dry signal).

    Returns
    -------
    dict
        ``{"input_db": ..., "input_si_sdr_db": ..., "<channel>_db": ..., ...}``.
    """
    if target not in sources:
        raise ValueError(f"target source {target!r} is not among the sources {list(sources)}")
    rirs = dict(rirs or {})
    for name, pos in sources.items():
        if name not in rirs:
            rirs[name] = np.asarray(room.rir(np.asarray(pos, float)), float)
    n = int(n_samples) if n_samples is not None else min(len(dry[s]) for s in sources)
    m0 = frontmost_mic(head) if ref_mic is None else int(ref_mic)
    channels = {"input": {s: rirs[s][m0] for s in sources}}
    for cname, d in designs.items():
        fir = d.fir if hasattr(d, "fir") else np.asarray(d)
        channels[cname] = {s: effective_response(rirs[s], fir) for s in sources}
    out: dict[str, float] = {}
    for cname, resp in channels.items():
        y_t = render(dry[target], resp[target], n)
        y = y_t.copy()
        for s in sources:
            if s != target:
                y += render(dry[s], resp[s], n)
        for m, v in TargetScorer(y_t, fs, metrics).score(y).items():
            out[column(cname, m)] = v
    return out


