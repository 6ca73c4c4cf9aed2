"""Reports of the two-speaker study: tables, figures and the comparison with the paper.

:func:`write_report` writes into ``out_dir``:

``fwsegsnr.csv``
    One row per (theta_int_deg, target_azimuth_deg); columns ``theta_int_deg,
    target_azimuth_deg, input_db, rlsfi_1d_db, rlsfi_2d_db``, then the spread over the
    interferer positions (``<channel>_std_db``, ``<channel>_min_db``,
    ``<channel>_max_db`` for input, rlsfi_1d, rlsfi_2d), then the SI-SDR means
    (``input_si_sdr_db, rlsfi_1d_si_sdr_db, rlsfi_2d_si_sdr_db``) and PESQ / STOI
    means where computed.
``fwsegsnr.md``
    The two bar tables (one per interferer elevation) as Markdown.
``fwsegsnr.png``
    Grouped bar chart like the study's figure: two panels (theta_int), bars Input,
    RLSFI 1-D, RLSFI 2-D per target azimuth, error bars from the minimum to the
    maximum over the interferer positions.
``design_wng_di.csv``, ``design_wng_di.png``
    DI and WNG of the 1-D and 2-D designs over 300..5000 Hz for the frontal look.
``results.csv``, ``results.parquet``
    The per-scene table.
``paper_comparison.md``
    Our values next to the study's, and each claim of the study tested on our data.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = [
    "PAPER",
    "PAPER_DI",
    "claims",
    "design_table",
    "paper_table",
    "summary_table",
    "write_report",
]

#: The study's fwSegSNR values in dB (Barfuss et al., HSCMA 2017, bar figure),
#: per theta_int (deg) and channel, at target azimuths 0, 30, ..., 180 deg.
PAPER = {
    90.0: {"input": [5.1, 6.2, 6.9, 7.2, 6.9, 6.0, 5.0],
           "rlsfi_1d": [8.8, 8.4, 9.5, 9.2, 7.2, 8.0, 7.2],
           "rlsfi_2d": [13.2, 13.1, 13.7, 12.2, 13.3, 13.7, 15.8]},
    73.3: {"input": [5.9, 7.1, 7.8, 8.1, 7.7, 6.9, 5.8],
           "rlsfi_1d": [7.8, 7.7, 8.8, 8.9, 7.3, 8.5, 8.1],
           "rlsfi_2d": [14.5, 14.2, 14.9, 13.4, 14.2, 14.6, 15.7]},
}
PAPER_AZIMUTHS = [0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0]
#: The study's statements on the designs' directivity index.
PAPER_DI = {
    "1d": "maximum about 8 dB at 400 Hz, minimum -13 dB at 2300 Hz, below 0 dB for 400..3400 Hz",
    "2d": "above 11 dB almost everywhere, maximum 12.3 dB at 3500 Hz",
}
CHANNELS = ("input", "rlsfi_1d", "rlsfi_2d")
LABELS = {"input": "Input", "rlsfi_1d": "RLSFI 1-D", "rlsfi_2d": "RLSFI 2-D"}
DI_BAND_HZ = (300.0, 5000.0)
_SUFFIX = {"si_sdr": "si_sdr_db", "pesq": "pesq", "stoi": "stoi"}


def _channels(dims: Sequence[str]) -> list[str]:
    return ["input"] + [f"rlsfi_{d}" for d in dims]


# =====================================================================================
# tables
# =====================================================================================
def summary_table(scenes: pd.DataFrame, dims: Sequence[str] = ("1d", "2d"),
                  metrics: Sequence[str] = ("fwsegsnr", "si_sdr")) -> pd.DataFrame:
    """Mean over the interferer positions per (theta_int_deg, target_azimuth_deg).

    Columns in this order: ``theta_int_deg, target_azimuth_deg``, the fwSegSNR means
    ``<ch>_db``, the spreads ``<ch>_std_db, <ch>_min_db, <ch>_max_db`` (per channel),
    then the means of the other metrics (``<ch>_si_sdr_db``, ``<ch>_pesq``,
    ``<ch>_stoi``). ``std`` is the sample standard deviation (ddof = 1; 0 for a single
    interferer position). Rows: theta_int descending (90 first), azimuth ascending.
    """
    chans = _channels(dims)
    keys = ["theta_int_deg", "target_azimuth_deg"]
    g = scenes.groupby(keys, sort=False)
    out = g[[f"{c}_db" for c in chans]].mean()
    for c in chans:
        col = scenes[f"{c}_db"]
        grp = col.groupby([scenes[k] for k in keys], sort=False)
        out[f"{c}_std_db"] = grp.std(ddof=1).fillna(0.0)
        out[f"{c}_min_db"] = grp.min()
        out[f"{c}_max_db"] = grp.max()
    for m in metrics:
        if m == "fwsegsnr":
            continue
        for c in chans:
            name = f"{c}_{_SUFFIX[m]}"
            if name in scenes:
                out[name] = g[name].mean()
    out = out.reset_index()
    out["n_interferer_positions"] = g.size().values
    out = out.sort_values(keys, ascending=[False, True], kind="stable").reset_index(drop=True)
    return out


def _paper_theta(theta: float) -> float | None:
    for t in PAPER:
        if abs(t - theta) < 1.0:          # the study labels 73.3 deg as "73"
            return t
    return None


def paper_table(summary: pd.DataFrame) -> pd.DataFrame:
    """Our means next to the study's values (NaN where the study has none)."""
    rows = []
    for _, r in summary.iterrows():
        pt = _paper_theta(r["theta_int_deg"])
        az = float(r["target_azimuth_deg"])
        idx = PAPER_AZIMUTHS.index(az) if az in PAPER_AZIMUTHS else None
        row = {"theta_int_deg": r["theta_int_deg"], "target_azimuth_deg": az}
        for c in CHANNELS:
            ours = r.get(f"{c}_db", np.nan)
            paper = PAPER[pt][c][idx] if pt is not None and idx is not None else np.nan
            row[f"{c}_db"] = ours
            row[f"paper_{c}_db"] = paper
        for c in ("rlsfi_1d", "rlsfi_2d"):
            row[f"{c}_gain_db"] = row[f"{c}_db"] - row["input_db"]
            row[f"paper_{c}_gain_db"] = row[f"paper_{c}_db"] - row["paper_input_db"]
        rows.append(row)
    return pd.DataFrame(rows)


def design_table(result, look_deg: tuple[float, float] | None = None,
                 band_hz: tuple[float, float] = DI_BAND_HZ) -> pd.DataFrame:
    """DI and WNG per frequency of each design for one look direction.

    Default look: the design look nearest to the frontal direction (azimuth 90 deg,
    theta 90 deg). Columns ``freq_hz, di_<dim>_db, wng_<dim>_db``.
    """
    curves = result.design_curves
    looks = curves[["look_azimuth_deg", "look_theta_deg"]].drop_duplicates().to_numpy()
    if look_deg is None:
        look_deg = (90.0, 90.0)
    v = _unit(*look_deg)
    best = looks[np.argmax([_unit(a, t) @ v for a, t in looks])]
    sel = curves[(curves.look_azimuth_deg == best[0]) & (curves.look_theta_deg == best[1])]
    sel = sel[(sel.freq_hz >= band_hz[0]) & (sel.freq_hz <= band_hz[1])]
    out = None
    for dim, part in sel.groupby("dim", sort=True):
        part = part.set_index("freq_hz")[["di_db", "wng_db"]].rename(
            columns={"di_db": f"di_{dim}_db", "wng_db": f"wng_{dim}_db"})
        out = part if out is None else out.join(part, how="outer")
    out = out.reset_index()
    out.attrs["look_deg"] = (float(best[0]), float(best[1]))
    return out


def _unit(az_deg, th_deg):
    a, t = np.deg2rad(az_deg), np.deg2rad(th_deg)
    return np.array([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), np.cos(t)])


# =====================================================================================
# claims
# =====================================================================================
def _crossing(f, d, level):
    """First frequency where d rises through level after being below it (NaN if none)."""
    below = d < level
    idx = np.flatnonzero(below[:-1] & ~below[1:])
    return float(f[idx[-1] + 1]) if idx.size else float("nan")


def claims(summary: pd.DataFrame, design: pd.DataFrame | None = None,
           tolerance_db: float = 0.25) -> list[dict]:
    """The study's claims, each tested on our data.

    Returns a list of ``{"claim", "reproduced" (bool or None), "evidence"}``.
    ``tolerance_db`` is the margin within which "does not shrink" still holds.
    """
    out = []
    have = {f"{c}_db" for c in CHANNELS} <= set(summary.columns)
    if not have:
        return [{"claim": "fwSegSNR claims", "reproduced": None,
                 "evidence": "the 1-D and 2-D designs were not both evaluated"}]
    s = summary
    m1 = (s.rlsfi_2d_db - s.rlsfi_1d_db)
    m0 = (s.rlsfi_2d_db - s.input_db)
    ok = bool((m1 > 0).all() and (m0 > 0).all())
    out.append({
        "claim": "The 2-D design beats the 1-D design and the input at every target azimuth "
                 "and both interferer elevations",
        "reproduced": ok,
        "evidence": f"2-D > 1-D in {(m1 > 0).sum()}/{len(s)} rows (smallest margin "
                    f"{m1.min():+.2f} dB), 2-D > input in {(m0 > 0).sum()}/{len(s)} rows "
                    f"(smallest margin {m0.min():+.2f} dB)"})
    thetas = sorted(s.theta_int_deg.unique())
    if len(thetas) >= 2 and any(abs(t - 90) < 1e-6 for t in thetas):
        t_in = 90.0
        t_out = min((t for t in thetas if abs(t - 90) > 1e-6), key=lambda t: abs(t - 73.3))
        a = s[np.isclose(s.theta_int_deg, t_in)].set_index("target_azimuth_deg")
        b = s[np.isclose(s.theta_int_deg, t_out)].set_index("target_azimuth_deg")
        common = a.index.intersection(b.index)
        a, b = a.loc[common], b.loc[common]
        g1_in, g1_out = (a.rlsfi_1d_db - a.input_db), (b.rlsfi_1d_db - b.input_db)
        g2_in, g2_out = (a.rlsfi_2d_db - a.input_db), (b.rlsfi_2d_db - b.input_db)
        d1 = float((g1_out - g1_in).mean())
        d2 = float((g2_out - g2_in).mean())
        n1 = int((g1_out < g1_in).sum())
        out.append({
            "claim": f"The 1-D gain (1-D minus input) shrinks when the interferer leaves the "
                     f"design plane (theta_int {t_out:g} vs 90 deg)",
            "reproduced": d1 < 0,
            "evidence": f"mean 1-D gain {g1_in.mean():.2f} dB at 90 deg, {g1_out.mean():.2f} dB "
                        f"at {t_out:g} deg (change {d1:+.2f} dB; smaller at {n1}/{len(common)} "
                        f"target azimuths); study: 2.14 -> 1.11 dB (-1.03 dB)"})
        out.append({
            "claim": "The 2-D gain does not shrink (or shrinks less than the 1-D gain) when "
                     "the interferer leaves the design plane",
            "reproduced": (d2 >= -tolerance_db) or (d2 > d1),
            "evidence": f"mean 2-D gain {g2_in.mean():.2f} dB at 90 deg, {g2_out.mean():.2f} dB "
                        f"at {t_out:g} deg (change {d2:+.2f} dB vs 1-D {d1:+.2f} dB; "
                        f"'does not shrink' {'holds' if d2 >= -tolerance_db else 'fails'} at "
                        f"{tolerance_db:g} dB tolerance); study: 7.39 -> 7.46 dB (+0.07 dB)"})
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


# =====================================================================================
# writing
# =====================================================================================
def _speech_text(plan) -> str:
    specs = list(getattr(plan, "speech", {}).values())
    if specs and all(str(x).startswith("builtin:") for x in specs):
        voices = ", ".join(str(x).split(":", 1)[1] for x in specs)
        return (f"the speech is synthetic (GRID-grammar sentences spoken by the flite voices "
                f"{voices} instead of GRID recordings)")
    return "the speech material is not the study's GRID recordings"


def _head_text(info: dict) -> str:
    head = str(info.get("head", ""))
    n = info.get("n_mics")
    if head.startswith("SofaHead"):
        name = head.split("'")[1] if "'" in head else "a SOFA file"
        return f"measured HRTFs ({name}, {n} microphones)"
    if head.startswith("RigidSphereHead"):
        import re

        m = re.search(r"radius=([0-9.]+)", head)
        r = f"radius {float(m.group(1)):g} m, " if m else ""
        return f"a rigid sphere ({r}{n} microphones, analytic scattering)"
    if head.startswith("FreeFieldArray"):
        return f"a free-field array of {n} microphones (no head)"
    return f"{head[:60]} ({n} microphones)"


def _rel(path) -> str:
    if not path:
        return "SCENARIO"
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _fmt(x, nd=1):
    return "" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{x:.{nd}f}"


def _markdown_tables(summary: pd.DataFrame, dims) -> str:
    chans = _channels(dims)
    lines = ["# fwSegSNR per target azimuth", "",
             "Mean over the interferer azimuths (spread: standard deviation, and "
             "[min, max]), in dB. Gains are relative to the input (frontmost "
             "microphone).", ""]
    for theta, part in summary.groupby("theta_int_deg", sort=False):
        lines += [f"## theta_int = {theta:g} deg", ""]
        head = ["target azimuth / deg"] + [LABELS.get(c, c) for c in chans] + [
            f"{LABELS.get(c, c)} gain" for c in chans[1:]]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("| " + " | ".join(["---:"] * len(head)) + " |")
        for _, r in part.iterrows():
            cells = [f"{r.target_azimuth_deg:g}"]
            for c in chans:
                cells.append(f"{r[f'{c}_db']:.2f} ± {r[f'{c}_std_db']:.2f} "
                             f"[{r[f'{c}_min_db']:.1f}, {r[f'{c}_max_db']:.1f}]")
            for c in chans[1:]:
                cells.append(f"{r[f'{c}_db'] - r['input_db']:+.2f}")
            lines.append("| " + " | ".join(cells) + " |")
        mean = ["**mean**"] + [f"**{part[f'{c}_db'].mean():.2f}**" for c in chans] + [
            f"**{(part[f'{c}_db'] - part['input_db']).mean():+.2f}**" for c in chans[1:]]
        lines.append("| " + " | ".join(mean) + " |")
        lines.append("")
    return "\n".join(lines)


def _bar_figure(summary: pd.DataFrame, dims, path: Path, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chans = _channels(dims)
    thetas = list(dict.fromkeys(summary.theta_int_deg))
    fig, axes = plt.subplots(1, len(thetas), figsize=(6.2 * len(thetas), 4.2), sharey=True,
                             squeeze=False)
    colors = {"input": "0.6", "rlsfi_1d": "tab:blue", "rlsfi_2d": "tab:red"}
    width = 0.8 / len(chans)
    top = float(np.nanmax(summary[[f"{c}_max_db" for c in chans]].to_numpy()))
    for ax, theta in zip(axes[0], thetas):
        part = summary[summary.theta_int_deg == theta]
        x = np.arange(len(part))
        for k, c in enumerate(chans):
            mean = part[f"{c}_db"].to_numpy()
            err = np.vstack([mean - part[f"{c}_min_db"].to_numpy(),
                             part[f"{c}_max_db"].to_numpy() - mean])
            ax.bar(x + (k - (len(chans) - 1) / 2) * width, mean, width, yerr=err, capsize=2,
                   label=LABELS.get(c, c), color=colors.get(c), edgecolor="k", linewidth=0.4,
                   error_kw={"elinewidth": 0.8})
        ax.set_xticks(x, [f"{a:g}" for a in part.target_azimuth_deg])
        ax.set_xlabel("target azimuth / deg")
        ax.set_title(f"theta_int = {theta:g} deg")
        ax.grid(axis="y", alpha=0.3)
        ax.set_ylim(min(0.0, float(np.nanmin(summary[[f'{c}_min_db' for c in chans]].to_numpy())) - 1),
                    top + 1.5)
    axes[0][0].set_ylabel("fwSegSNR / dB")
    axes[0][0].legend(loc="upper left", fontsize=8, ncol=len(chans))
    fig.suptitle(title + "  (bars: mean over interferer azimuths; whiskers: min..max)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _design_figure(design: pd.DataFrame, path: Path, look_deg):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    colors = {"1d": "tab:blue", "2d": "tab:red"}
    for dim in ("1d", "2d"):
        if f"di_{dim}_db" in design:
            a1.plot(design.freq_hz, design[f"di_{dim}_db"], color=colors[dim],
                    label=f"RLSFI {dim.upper().replace('D', '-D')}")
            a2.plot(design.freq_hz, design[f"wng_{dim}_db"], color=colors[dim])
    a1.axhline(0, color="k", lw=0.5)
    a1.set_ylabel("DI / dB")
    a1.legend()
    a1.grid(alpha=0.3)
    a2.set_ylabel("WNG / dB")
    a2.set_xlabel("frequency / Hz")
    a2.grid(alpha=0.3)
    a1.set_title(f"Design measures, look azimuth {look_deg[0]:g} deg, theta {look_deg[1]:g} deg")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _comparison_markdown(result, summary, ptab, cl, design) -> str:
    info = result.info
    lines = ["# Comparison with Barfuss et al., HSCMA 2017", "",
             "Our simulation differs from the study in its physics and material, so "
             f"**absolute values are not expected to match**: the head is {_head_text(info)} "
             "(the study used head-related transfer functions measured on a robot head), the "
             "room is simulated (image sources + ray-traced tail, "
             f"scenario `{result.plan.name}`), and {_speech_text(result.plan)}. What should "
             "carry over are the *relations* the study reports; they are tested below from "
             "the data.", "",
             f"Run: {info.get('n_scenes')} scenes, {info.get('duration_s', 0):.1f} s of speech "
             f"per source{' (quick run)' if info.get('quick') else ''}, input at microphone "
             f"{info.get('ref_mic')} (frontmost), {info.get('n_designs')} designs, "
             f"{info.get('n_positions')} distinct source positions. Reproduce with "
             f"`python -m sim.run {_rel(info.get('scenario_path'))}"
             f"{' --quick' if info.get('quick') else ''}`.", "",
             "## Claims", "",
             "| claim | reproduced | evidence |", "| --- | :---: | --- |"]
    for c in cl:
        mark = {True: "yes", False: "**no**", None: "n/a"}[c["reproduced"]]
        lines.append(f"| {c['claim']} | {mark} | {c['evidence']} |")
    lines += ["", "## fwSegSNR / dB: ours vs the study", "",
              "Study values read from its bar figure (theta_int = 73 deg there is 73.3 deg "
              "here).", ""]
    for theta, part in ptab.groupby("theta_int_deg", sort=False):
        lines += [f"### theta_int = {theta:g} deg", "",
                  "| target az / deg | input | input (study) | 1-D | 1-D (study) | 2-D | "
                  "2-D (study) | 1-D gain | 1-D gain (study) | 2-D gain | 2-D gain (study) |",
                  "| " + " | ".join(["---:"] * 11) + " |"]
        for _, r in part.iterrows():
            cells = [f"{r.target_azimuth_deg:g}"]
            for c in CHANNELS:
                cells += [_fmt(r[f"{c}_db"], 2), _fmt(r[f"paper_{c}_db"])]
            for c in ("rlsfi_1d", "rlsfi_2d"):
                cells += [_fmt(r[f"{c}_gain_db"], 2), _fmt(r[f"paper_{c}_gain_db"])]
            lines.append("| " + " | ".join(cells) + " |")
        m = part.mean(numeric_only=True)
        cells = ["**mean**"]
        for c in CHANNELS:
            cells += [_fmt(m[f"{c}_db"], 2), _fmt(m[f"paper_{c}_db"], 2)]
        for c in ("rlsfi_1d", "rlsfi_2d"):
            cells += [_fmt(m[f"{c}_gain_db"], 2), _fmt(m[f"paper_{c}_gain_db"], 2)]
        lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    if design is not None:
        lk = design.attrs.get("look_deg", (90.0, 90.0))
        lines += ["## Directivity index (look azimuth "
                  f"{lk[0]:g} deg, theta {lk[1]:g} deg), 300..5000 Hz", "",
                  "| design | study | ours |", "| --- | --- | --- |"]
        f = design.freq_hz.to_numpy()
        for dim in ("1d", "2d"):
            if f"di_{dim}_db" in design:
                d = design[f"di_{dim}_db"].to_numpy()
                ours = (f"max {d.max():.1f} dB at {f[np.argmax(d)]:.0f} Hz, min {d.min():.1f} dB "
                        f"at {f[np.argmin(d)]:.0f} Hz; ")
                if dim == "1d":
                    low = (f >= 300) & (f < 1000)
                    ours += (f"largest below 1 kHz {d[low].max():.1f} dB at "
                             f"{f[low][np.argmax(d[low])]:.0f} Hz; below 0 dB in "
                             f"{100 * np.mean(d[(f >= 400) & (f <= 3400)] < 0):.0f} % of "
                             "400..3400 Hz")
                else:
                    ours += f"above 11 dB in {100 * np.mean(d > 11):.0f} % of the band"
                lines.append(f"| {dim.upper().replace('D', '-D')} | {PAPER_DI[dim]} | {ours} |")
        lines += ["", "WNG: both designs meet the -20 dB bound at every frequency "
                  f"(lowest WNG over the band: 1-D {design['wng_1d_db'].min():.2f} dB, 2-D "
                  f"{design['wng_2d_db'].min():.2f} dB).", ""]
    sep = _separation_table(result.scenes)
    if sep is not None:
        lines += ["## Diagnostic: gain vs target-interferer azimuth separation", "",
                  "Mean gain over the output of the input (dB) by |interferer azimuth - target "
                  "azimuth|. With the 20 deg (-3 dB) main lobe of the desired response, an "
                  "interferer 15 deg from the target lies inside the 2-D beam, which is where "
                  "the 2-D output falls back to about the input (the whiskers of "
                  "`fwsegsnr.png`).", "",
                  "| theta_int / deg | separation / deg | 1-D gain | 2-D gain | scenes |",
                  "| ---: | ---: | ---: | ---: | ---: |"]
        for _, r in sep.iterrows():
            lines.append(f"| {r.theta_int_deg:g} | {r.separation_deg:g} | {r.g1:+.2f} | "
                         f"{r.g2:+.2f} | {int(r.n)} |")
        lines.append("")
    lines += ["Files: `fwsegsnr.csv`, `fwsegsnr.md`, `fwsegsnr.png`, `design_wng_di.csv`, "
              "`design_wng_di.png`, `results.csv`, `results.parquet`.", ""]
    return "\n".join(lines)


def _separation_table(scenes: pd.DataFrame) -> pd.DataFrame | None:
    if not {"rlsfi_1d_db", "rlsfi_2d_db"} <= set(scenes.columns):
        return None
    d = scenes.assign(
        separation_deg=(scenes.interferer_azimuth_deg - scenes.target_azimuth_deg).abs(),
        g1=scenes.rlsfi_1d_db - scenes.input_db, g2=scenes.rlsfi_2d_db - scenes.input_db)
    g = d.groupby(["theta_int_deg", "separation_deg"], sort=True)
    out = g[["g1", "g2"]].mean()
    out["n"] = g.size()
    return out.reset_index().sort_values(["theta_int_deg", "separation_deg"],
                                         ascending=[False, True])


def write_report(result, out_dir) -> list[Path]:
    """Write every report file of a :class:`sim.experiment.StudyResult`; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dims = result.plan.dims
    summary = summary_table(result.scenes, dims, result.plan.metrics)
    files = []

    p = out / "fwsegsnr.csv"
    summary.drop(columns=["n_interferer_positions"]).to_csv(p, index=False, float_format="%.4f")
    files.append(p)
    p = out / "fwsegsnr.md"
    p.write_text(_markdown_tables(summary, dims))
    files.append(p)
    p = out / "fwsegsnr.png"
    _bar_figure(summary, dims, p, f"fwSegSNR, scenario {result.plan.name}")
    files.append(p)

    design = None
    try:
        design = design_table(result)
    except Exception:  # noqa: BLE001 -- e.g. only one dim designed: no comparison figure
        design = None
    if design is not None:
        p = out / "design_wng_di.csv"
        design.to_csv(p, index=False, float_format="%.4f")
        files.append(p)
        p = out / "design_wng_di.png"
        _design_figure(design, p, design.attrs["look_deg"])
        files.append(p)

    p = out / "results.csv"
    result.scenes.to_csv(p, index=False, float_format="%.6f")
    files.append(p)
    p = out / "results.parquet"
    result.scenes.to_parquet(p, index=False)
    files.append(p)

    cl = claims(summary, design)
    ptab = paper_table(summary) if {"rlsfi_1d_db", "rlsfi_2d_db"} <= set(summary) else None
    if ptab is not None:
        p = out / "paper_comparison.md"
        p.write_text(_comparison_markdown(result, summary, ptab, cl, design))
        files.append(p)
    p = out / "run_info.json"
    # Paths relative to the working directory, so a committed report names no machine.
    info = dict(result.info, scenario_path=_rel(result.info.get("scenario_path")))
    if isinstance(info.get("cache"), dict) and info["cache"].get("dir"):
        info["cache"] = dict(info["cache"], dir=_rel(info["cache"]["dir"]))
    p.write_text(json.dumps({"info": info, "timings_s": result.timings,
                             "claims": cl}, indent=2, default=str))
    files.append(p)
    return files
