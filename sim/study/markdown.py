"""The study's Markdown tables: fwSegSNR per target azimuth (``fwsegsnr.md``), the
ranking of the methods (``ranking.md``) and every metric per channel (``metrics.md``).

Channels are labelled as the method registry says (:func:`beamforming.colours.method_label`);
metrics as :data:`sim.metrics.METRICS` says.
"""

from __future__ import annotations

import pandas as pd

from beamforming.colours import method_label
from beamforming.registry import METHODS
from sim.metrics import METRICS
from sim.study.tables import channels

__all__ = ["fwsegsnr_markdown", "ranking_markdown", "metrics_markdown"]


def fwsegsnr_markdown(summary: pd.DataFrame, methods) -> str:
    """:func:`sim.study.tables.summary_table` as Markdown (``fwsegsnr.md``): per
    interferer elevation, each channel's mean fwSegSNR with its spread, and the gains."""
    chans = channels(methods)
    lines = ["# fwSegSNR per target azimuth", "",
             "Mean over the interferer azimuths (spread: standard deviation, and "
             "[min, max]), in dB. Gains are relative to the input (frontmost "
             "microphone).", ""]
    for theta, part in summary.groupby("theta_int_deg", sort=False):
        lines += [f"## theta_int = {theta:g} deg", ""]
        head = ["target azimuth / deg"] + [method_label(c) for c in chans] + [
            f"{method_label(c)} gain" for c in chans[1:]]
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


def ranking_markdown(scenes: pd.DataFrame, methods) -> str:
    """Methods ranked by their mean fwSegSNR gain over the input, per interferer
    elevation and over all scenes; oracle methods are listed apart, as upper bounds."""
    fixed = [m for m in methods if METHODS[m].kind == "fixed"]
    bounds = [m for m in methods if METHODS[m].kind != "fixed"]
    conds = [(f"theta_int = {t:g} deg", scenes[scenes.theta_int_deg == t])
             for t in dict.fromkeys(scenes.theta_int_deg)] + [("all scenes", scenes)]
    lines = ["# Ranking of the beamformers", "",
             "Mean fwSegSNR gain over the input (frontmost microphone) in dB, over the "
             "scenes of each condition (spread: standard deviation over the scenes). "
             "Oracle designs know each scene's true interference cross-spectra: they are "
             "upper bounds, not fixed designs, and are not ranked.", ""]
    for title, part in conds:
        lines += [f"## {title} ({len(part)} scenes)", "",
                  "| rank | method | mean gain / dB | std / dB | scenes with gain > 0 |",
                  "| ---: | --- | ---: | ---: | ---: |"]
        gains = {m: part[f"{m}_db"] - part["input_db"] for m in methods}
        order = sorted(fixed, key=lambda m: -gains[m].mean())
        for i, m in enumerate(order + bounds):
            g = gains[m]
            rank = str(i + 1) if m in fixed else "upper bound"
            lines.append(f"| {rank} | {method_label(m)} (`{m}`) | {g.mean():+.2f} | "
                         f"{g.std(ddof=1) if len(g) > 1 else 0.0:.2f} | "
                         f"{int((g > 0).sum())} of {len(g)} |")
        lines.append("")
    return "\n".join(lines)


def metrics_markdown(table: pd.DataFrame, metrics) -> str:
    """:func:`sim.study.tables.metric_table` as Markdown (``metrics.md``): one table per condition, a row per channel."""
    ms = [METRICS[m] for m in metrics if m in METRICS]
    lines = ["# Every metric per channel", "",
             "Mean over the scenes of each condition; the gain is the channel's mean minus "
             "the input's (frontmost microphone).", ""]
    head = ["channel"] + [f"{m.axis_label}" for m in ms] + [f"{m.label} gain" for m in ms]
    for title, part in table.groupby("condition", sort=False):
        lines += [f"## {title} ({int(part.n_scenes.iloc[0])} scenes)", "",
                  "| " + " | ".join(head) + " |",
                  "| --- | " + " | ".join(["---:"] * (len(head) - 1)) + " |"]
        for _, r in part.iterrows():
            cells = [method_label(r.channel)] + [f"{r[m.name]:.3f}" for m in ms] + [
                "" if r.channel == "input" else f"{r[f'{m.name}_gain']:+.3f}" for m in ms]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)
