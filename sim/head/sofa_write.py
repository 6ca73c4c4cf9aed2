"""Exporting any head model as a SimpleFreeFieldHRIR SOFA file (:func:`write_sofa`),
which :class:`sim.head.sofa.SofaHead` reads back exactly."""

from __future__ import annotations

import datetime as _dt
import warnings
from pathlib import Path

import numpy as np

from sim.checks import sampling_rate
from sim.geometry import Directions
from sim.head.base import check_distance
from sim.head.sofa_format import DELAY_ATTRIBUTE, SOURCE_MODEL_ATTRIBUTE, _ours_to_sofa

__all__ = ["write_sofa", "impulse_responses"]


def write_sofa(head, path, directions: Directions, fs: float = 16000, n_taps: int = 256,
               distance=None, *, delay_samples: int | None = None, title: str | None = None,
               comment: str | None = None) -> Path:
    """Export a head model as a SimpleFreeFieldHRIR SOFA file (verified by sofar).

    The impulse responses are ``irfft(H(f_k) exp(-2j pi f_k D / fs), n_taps)`` with
    ``H = head.transfer(rfftfreq(n_taps, 1/fs), directions, distance)``: the head model's
    normalised transfer (relative to the free field at the head centre) with a
    *modelling delay* of ``D = delay_samples`` samples (default ``n_taps // 4``) so that
    the microphones that lead the head centre stay causal. It is **not** a propagation
    delay. ``D`` is stored in the custom global attribute ``HeadroomDelaySamples``
    (also explained in ``GLOBAL_Comment``); :class:`SofaHead` removes it exactly, so
    reading at the same ``fs`` reproduces ``H`` at the rfft bins (the Nyquist bin of an
    even ``n_taps`` only in its real part). Responses longer than ``n_taps`` wrap
    around (time aliasing): choose ``n_taps`` large enough for the model.

    SourcePosition is written in SOFA spherical degrees (azimuth, elevation, radius);
    the radius is ``distance``, else the head's ``source_distance`` /
    ``measurement_distance``; for a plane-wave model a nominal 1 m is written and the
    attribute ``HeadroomSourceModel = "plane wave"`` tells the reader. ReceiverPosition
    is ``mic_positions_m`` rotated into SOFA's listener frame (x front, y left).

    Returns the path written (must end in ``.sofa``).
    """
    import sofar

    fs, n_taps, d, path = _checked_inputs(head, directions, fs, n_taps, delay_samples,
                                          path)
    pos = np.atleast_2d(np.asarray(head.mic_positions_m, dtype=float))
    n_mics = pos.shape[0]
    ir = impulse_responses(head, directions, fs, n_taps, d, distance, n_mics)
    r, plane = _source_radius(head, distance, directions.n)
    az, el = directions.to_sofa()

    s = sofar.Sofa("SimpleFreeFieldHRIR")
    s.Data_IR = ir
    s.Data_Delay = np.zeros((1, n_mics))
    s.Data_SamplingRate = fs
    s.SourcePosition = np.stack([az, el, r], axis=1)
    s.SourcePosition_Type = "spherical"
    s.SourcePosition_Units = "degree, degree, metre"
    s.ReceiverPosition = _ours_to_sofa(pos)
    s.ListenerPosition = np.zeros((1, 3))
    s.ListenerView = np.array([[1.0, 0.0, 0.0]])
    s.ListenerUp = np.array([[0.0, 0.0, 1.0]])
    _set_global_attributes(s, type(head).__name__, n_mics, d, plane, title, comment)
    s.verify()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sofar.write_sofa(str(path), s)
    return path


def _checked_inputs(head, directions, fs, n_taps, delay_samples, path):
    """Refuse a bad head, directions, ``fs``, ``n_taps``, delay or file name.

    Returns ``(fs, n_taps, delay_samples, path)`` as float, int, int and Path.
    """
    if not (hasattr(head, "transfer") and hasattr(head, "mic_positions_m")):
        raise ValueError("head must have transfer() and mic_positions_m (a HeadModel)")
    if not isinstance(directions, Directions):
        raise ValueError("directions must be a sim.geometry.Directions")
    fs = sampling_rate(fs)
    if int(n_taps) != n_taps or n_taps < 4:
        raise ValueError(f"n_taps must be an integer >= 4, got {n_taps}")
    n_taps = int(n_taps)
    d = n_taps // 4 if delay_samples is None else delay_samples
    if int(d) != d or not 0 <= d < n_taps:
        raise ValueError(f"delay_samples must be an integer in [0, n_taps), got {d}")
    d = int(d)
    path = Path(path)
    if path.suffix != ".sofa":
        raise ValueError(f"the SOFA file name must end in '.sofa', got {path.name}")
    return fs, n_taps, d, path


def impulse_responses(head, directions, fs, n_taps, d, distance, n_mics):
    """The head's transfers with a ``d``-sample modelling delay, as impulse responses.

    Returns an ndarray of shape (M directions, N mics, n_taps).
    """
    f = np.fft.rfftfreq(n_taps, 1.0 / fs)
    h_f = np.asarray(head.transfer(f, directions, distance))
    if h_f.shape != (f.size, directions.n, n_mics):
        raise ValueError(f"head.transfer returned shape {h_f.shape}, expected "
                         f"{(f.size, directions.n, n_mics)}")
    if not np.all(np.isfinite(h_f)):
        raise ValueError("head.transfer returned non-finite values")
    x = h_f * np.exp(-2j * np.pi * f * d / fs)[:, None, None]
    return np.fft.irfft(x, n=n_taps, axis=0).transpose(1, 2, 0)         # (M, N, L)


def _source_radius(head, distance, n_directions):
    """The SourcePosition radius per direction, m, and whether it is a plane-wave model.

    ``distance``, else the head's ``source_distance`` / ``measurement_distance``; a
    nominal 1 m (and ``plane = True``) when none is finite.
    """
    r = check_distance(distance, n_directions)
    plane = False
    if r is None:
        r0 = getattr(head, "source_distance", None)
        if r0 is None:
            r0 = getattr(head, "measurement_distance", None)
        if r0 is None or not np.isfinite(r0):
            plane, r0 = True, 1.0
        r = np.full(n_directions, float(r0))
    return r, plane


def _set_global_attributes(s, name, n_mics, d, plane, title, comment):
    """The GLOBAL_* metadata and headroom's delay / source-model attributes of ``s``."""
    now = _dt.datetime.now().strftime("%Y-%m-%d %H:%M:%S")
    try:
        from sim import __version__ as version
    except ImportError:  # pragma: no cover
        version = ""
    s.GLOBAL_ApplicationName = "headroom"
    s.GLOBAL_ApplicationVersion = str(version)
    s.GLOBAL_Title = title or f"headroom {name} head model"
    s.GLOBAL_Comment = comment or (
        f"Synthetic head model ({name}, {n_mics} microphones) computed by headroom, not a "
        "measurement. Impulse responses are relative to the free-field pressure at the "
        f"head centre (head absent); they contain a modelling delay of {d} samples "
        f"(stored in HeadroomDelaySamples) and no propagation delay. "
        + ("Plane-wave model: the source radius 1 m is nominal."
           if plane else "Point-source model at the given SourcePosition radius."))
    s.GLOBAL_AuthorContact = "headroom"
    s.GLOBAL_Organization = "headroom"
    s.GLOBAL_License = "generated data, no restrictions"
    s.GLOBAL_DatabaseName = "headroom"
    s.GLOBAL_ListenerShortName = name
    s.GLOBAL_History = f"written by headroom write_sofa on {now}"
    s.GLOBAL_DateCreated = now
    s.GLOBAL_DateModified = now
    s.GLOBAL_RoomType = "free field"
    s.add_attribute(DELAY_ATTRIBUTE, str(d))
    s.add_attribute(SOURCE_MODEL_ATTRIBUTE, "plane wave" if plane else "point source")
