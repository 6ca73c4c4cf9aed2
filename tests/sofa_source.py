"""A measured source directivity for tests: a cap's pattern written as a SOFA file."""

import numpy as np
import sofar

from sim.geometry import fibonacci_grid


def write_cap_sofa(path, cap, view=(1.0, 0.0, 0.0), up=(0.0, 0.0, 1.0), n_dir=800,
                    spherical=False, fs=16000, n_taps=128):
    """A GeneralFIR file of the cap's pattern (delayed by 32 samples), receivers at 2 m
    around a source at (1, 2, 3) with the given view/up."""
    view, up = np.asarray(view, float), np.asarray(up, float)
    left = np.cross(up, view)
    g = fibonacci_grid(n_dir).vectors                          # local (front +x)
    freqs = np.fft.rfftfreq(n_taps, 1 / fs)
    D = cap.pattern(freqs, g[:, 0]) * np.exp(-2j * np.pi * freqs * 32 / fs)[:, None]
    ir = np.fft.irfft(D.T, n=n_taps, axis=-1)[None]            # (1, R, N)
    src = np.array([1.0, 2.0, 3.0])
    world = g @ np.stack([view, left, up])                     # local -> file frame
    s = sofar.Sofa("GeneralFIR")
    s.Data_IR = ir
    s.Data_SamplingRate = float(fs)
    s.SourcePosition = src[None]
    s.SourcePosition_Type, s.SourcePosition_Units = "cartesian", "metre"
    s.add_variable("SourceView", view[None], "double", "IC")
    s.add_variable("SourceUp", up[None], "double", "IC")
    s.add_attribute("SourceView_Type", "cartesian")
    s.add_attribute("SourceView_Units", "metre")
    s.Data_Delay = np.zeros((1, n_dir))
    rec = src + 2.0 * world
    if spherical:
        rel = rec - src
        az = np.degrees(np.arctan2(rel[:, 1], rel[:, 0]))
        el = np.degrees(np.arcsin(rel[:, 2] / 2.0))
        s.ReceiverPosition = np.stack([az, el, np.full(len(az), 2.0)], 1) \
            + 0.0  # positions relative to the source: the source sits at the origin
        s.SourcePosition = np.zeros((1, 3))
        s.ReceiverPosition_Type = "spherical"
        s.ReceiverPosition_Units = "degree, degree, metre"
    else:
        s.ReceiverPosition = rec
    s.EmitterPosition = np.zeros((1, 3))
    sofar.write_sofa(str(path), s, compression=0)
    return freqs, D
