"""The study's claims, each tested on our data (the evidence sentences are computed
from the per-scene, summary and design tables); the fwSegSNR claims are decided with
95 % intervals over the study's repetitions and an equivalence test (:mod:`sim.stats`)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from sim.evaluate.tables import CHANNELS, KEYS, repetition_means
from sim.stats import Interval, equivalent, mean_interval, p_text

__all__ = ["EQUIVALENCE_MARGIN_DB", "claims"]


def _crossing(f, d, level):
    """First frequency where d rises through level after being below it (NaN if none)."""
    below = d < level
    idx = np.flatnonzero(below[:-1] & ~below[1:])
    return float(f[idx[-1] + 1]) if idx.size else float("nan")


#: Equivalence margin of "the 2-D gain does not shrink", dB: half of the 1-D gain's
#: change the study reports (2.14 -> 1.11 dB), so that "does not shrink" means "changes
#: by less than half of what the 1-D gain loses".
EQUIVALENCE_MARGIN_DB = 0.5


def _positive(iv: Interval) -> bool:
    """Above 0 at 95 % (the estimate alone without an interval)."""
    return bool(iv.low > 0) if np.isfinite(iv.low) else bool(iv.estimate > 0)


def _beats_claim(scenes: pd.DataFrame) -> dict:
    """2-D above 1-D and above the input in every (theta_int, target azimuth) row, each
    difference's 95 % interval over the repetitions above 0."""
    d21, d20 = [], []
    for _, part in scenes.groupby(KEYS, sort=False):
        d21.append(mean_interval(repetition_means(part, part.rlsfi_2d_db - part.rlsfi_1d_db)))
        d20.append(mean_interval(repetition_means(part, part.rlsfi_2d_db - part.input_db)))
    n21, n20 = sum(map(_positive, d21)), sum(map(_positive, d20))
    w21, w20 = min(d21, key=lambda i: i.estimate), min(d20, key=lambda i: i.estimate)
    how = ("with the 95 % interval above 0" if all(np.isfinite(i.low) for i in d21 + d20)
           else "(one repetition: the estimates alone, no interval)")
    return {
        "claim": "The 2-D design beats the 1-D design and the input at every target azimuth "
                 "and both interferer elevations",
        "reproduced": bool(n21 == len(d21) and n20 == len(d20)),
        "evidence": f"2-D > 1-D {how} in {n21}/{len(d21)} rows "
                    f"(smallest margin {w21.text(2, sign=True)} dB), 2-D > input in "
                    f"{n20}/{len(d20)} rows (smallest margin {w20.text(2, sign=True)} dB)"}


def _elevation_claims(scenes: pd.DataFrame, t_out: float, margin_db: float) -> list[dict]:
    """The 1-D gain shrinks out of the design plane (95 % interval of the change below
    0); the 2-D gain does not (TOST within the margin) or shrinks less than the 1-D."""
    a = scenes[np.isclose(scenes.theta_int_deg, 90.0)]
    b = scenes[np.isclose(scenes.theta_int_deg, t_out)]
    common = sorted(set(a.target_azimuth_deg) & set(b.target_azimuth_deg))
    a, b = a[a.target_azimuth_deg.isin(common)], b[b.target_azimuth_deg.isin(common)]
    g = {(m, t): repetition_means(p, p[f"{m}_db"] - p.input_db)
         for m in ("rlsfi_1d", "rlsfi_2d") for t, p in (("in", a), ("out", b))}
    d1 = g[("rlsfi_1d", "out")] - g[("rlsfi_1d", "in")]
    d2 = g[("rlsfi_2d", "out")] - g[("rlsfi_2d", "in")]
    iv1, iv2, iv21 = mean_interval(d1), mean_interval(d2), mean_interval(d2 - d1)
    shrinks = bool(iv1.high < 0) if np.isfinite(iv1.high) else bool(iv1.estimate < 0)
    same, p = equivalent(d2, margin_db)
    less = _positive(iv21)
    txt = {k: mean_interval(v).text(2) for k, v in g.items()}
    one = len(d1) < 2       # no interval, and no test, from a single repetition
    n = ("one repetition: estimates alone, no interval" if one
         else f"95 % intervals over {len(d1)} repetitions")
    return [{
        "claim": f"The 1-D gain (1-D minus input) shrinks when the interferer leaves the "
                 f"design plane (theta_int {t_out:g} vs 90 deg)",
        "reproduced": shrinks,
        "evidence": f"mean 1-D gain {txt[('rlsfi_1d', 'in')]} dB at 90 deg, "
                    f"{txt[('rlsfi_1d', 'out')]} dB at {t_out:g} deg (change "
                    f"{iv1.text(2, sign=True)} dB, {n}; criterion: the "
                    + ("estimate below 0" if one else "change's interval below 0")
                    + "); study: 2.14 -> 1.11 dB (-1.03 dB)"}, {
        "claim": "The 2-D gain does not shrink (or shrinks less than the 1-D gain) when "
                 "the interferer leaves the design plane",
        "reproduced": bool(same or less),
        "evidence": f"mean 2-D gain {txt[('rlsfi_2d', 'in')]} dB at 90 deg, "
                    f"{txt[('rlsfi_2d', 'out')]} dB at {t_out:g} deg (change "
                    f"{iv2.text(2, sign=True)} dB vs 1-D {iv1.text(2, sign=True)} dB); "
                    + (f"'does not shrink' cannot be tested with one repetition; 2-D "
                       f"change minus 1-D change {iv21.text(2, sign=True)} dB (estimate "
                       f"{'above' if less else 'not above'} 0, no interval)" if one else
                       f"'does not shrink' {'holds' if same else 'is not shown'}: equivalence "
                       f"test (TOST) within +/-{margin_db:g} dB, {p_text(p)}; 2-D change "
                       f"minus 1-D change {iv21.text(2, sign=True)} dB "
                       f"({'above' if less else 'not above'} 0 at 95 %)")
                    + "; study: 7.39 -> 7.46 dB (+0.07 dB)"}]


def claims(summary: pd.DataFrame, design: pd.DataFrame | None = None,
           scenes: pd.DataFrame | None = None,
           margin_db: float = EQUIVALENCE_MARGIN_DB) -> list[dict]:
    """The study's claims, each tested on our data with the 95 % intervals over the
    repetitions (:mod:`sim.stats`; the estimates alone for a single repetition).

    Returns a list of ``{"claim", "reproduced" (bool or None), "evidence"}``.
    ``scenes``: the per-scene table (with its ``repetition`` column); without it the
    fwSegSNR claims are tested on the summary's rows as one repetition.
    ``margin_db``: the equivalence margin of "does not shrink".
    """
    out = []
    have = {f"{c}_db" for c in CHANNELS} <= set(summary.columns)
    if not have:
        return [{"claim": "fwSegSNR claims", "reproduced": None,
                 "evidence": "the 1-D and 2-D designs were not both evaluated"}]
    s = summary if scenes is None else scenes
    out.append(_beats_claim(s))
    thetas = sorted(s.theta_int_deg.unique())
    if len(thetas) >= 2 and any(abs(t - 90) < 1e-6 for t in thetas):
        t_out = min((t for t in thetas if abs(t - 90) > 1e-6), key=lambda t: abs(t - 73.3))
        out += _elevation_claims(s, t_out, margin_db)
    if design is not None and "di_1d_db" in design and "di_2d_db" in design:
        f = design.freq_hz.to_numpy()
        d1, d2 = design.di_1d_db.to_numpy(), design.di_2d_db.to_numpy()
        mid = (f >= 400) & (f <= 3400)
        low = (f >= 300) & (f < 1000)
        frac_neg = float(np.mean(d1[mid] < 0))
        lowmax = float(d1[low].max()) if low.any() else float("nan")
        f_lowmax = float(f[low][np.argmax(d1[low])]) if low.any() else float("nan")
        out.append({
            "claim": "1-D DI below 0 dB for 400..3400 Hz",
            "reproduced": bool(frac_neg >= 0.9),
            "evidence": f"ours: below 0 dB in {100 * frac_neg:.0f} % of 400..3400 Hz "
                        f"(criterion >= 90 %); 0 dB crossed upwards at "
                        f"{_crossing(f, d1, 0.0):.0f} Hz"})
        out.append({
            "claim": "1-D DI: maximum about 8 dB near 400 Hz, minimum about -13 dB near 2300 Hz",
            "reproduced": bool(abs(lowmax - 8) <= 3 and abs(f_lowmax - 400) <= 200
                               and abs(d1.min() + 13) <= 3 and abs(f[np.argmin(d1)] - 2300) <= 500),
            "evidence": f"ours: largest DI below 1 kHz {lowmax:.1f} dB at {f_lowmax:.0f} Hz, "
                        f"minimum {d1.min():.1f} dB at {f[np.argmin(d1)]:.0f} Hz (overall maximum "
                        f"{d1.max():.1f} dB at {f[np.argmax(d1)]:.0f} Hz); criterion: within 3 dB "
                        f"and 200 Hz / 500 Hz of the study's values"})
        frac11 = float(np.mean(d2 > 11))
        out.append({
            "claim": "2-D DI above 11 dB almost everywhere (300..5000 Hz), maximum 12.3 dB near 3500 Hz",
            "reproduced": bool(frac11 >= 0.8),
            "evidence": f"ours: above 11 dB in {100 * frac11:.0f} % of 300..5000 Hz, minimum "
                        f"{d2.min():.1f} dB at {f[np.argmin(d2)]:.0f} Hz, maximum {d2.max():.1f} dB "
                        f"at {f[np.argmax(d2)]:.0f} Hz (criterion: >= 80 % of the band)"})
        out.append({
            "claim": "The 2-D design is more directive than the 1-D design over the band",
            "reproduced": bool(np.all(d2 > d1)),
            "evidence": f"2-D DI minus 1-D DI: minimum {np.min(d2 - d1):+.1f} dB, mean "
                        f"{np.mean(d2 - d1):+.1f} dB over 300..5000 Hz"})
    return out
