"""Speech recognition in the study (metric ``asr``): utterances, columns, ``asr.csv``, figure.

For every target utterance that lies completely inside the scored signals, the study
recognises (:mod:`sim.asr`):

* ``dry``: the dry target speech (the recogniser's ceiling on the material);
* ``target_image``: the target alone at the frontmost microphone;
* ``input``: the mixture at the frontmost microphone;
* ``<method>``: each beamformer's output;
* ``<method>_target_image``: the target alone at each beamformer's output.

Utterance boundaries come from the speech material (:func:`sim.asr.target_utterances`),
shifted per channel by the direct-path delay of the target's response through it
(:func:`sim.asr.direct_path_delay`; the beamformers add their FIR modelling delay).
One set of utterances serves every channel: those that still end inside the signal
under the largest delay of the run.

Per-scene columns ``<signal>_keyword_accuracy``, ``<signal>_word_accuracy``,
``<signal>_wer`` (fractions); :func:`asr_table` averages them over the interferer
positions into the long form of ``asr.csv``. Every scene of a target position holds
the same utterances, so that mean equals the pooled score.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from beamforming.colours import method_colour, method_label
from sim.asr import AsrScore, Utterance, check_transcripts, target_utterances
from sim.study.tables import channels, theta_panels

__all__ = ["ASR_SCORES", "asr_columns", "asr_figure", "asr_markdown", "asr_signals",
           "asr_table", "check_study_transcripts", "image_signal", "score_columns",
           "study_utterances"]

#: The scores of every recognised signal (fractions; WER may exceed 1).
ASR_SCORES = ("keyword_accuracy", "word_accuracy", "wer")


def image_signal(channel: str) -> str:
    """Signal name of a channel's target image: ``target_image`` (input) or
    ``<method>_target_image``."""
    return "target_image" if channel == "input" else f"{channel}_target_image"


def asr_signals(methods: Sequence[str]) -> list[str]:
    """Signals in table order: dry, target image, input, then each method and its image."""
    out = ["dry", "target_image", "input"]
    for m in methods:
        out += [m, image_signal(m)]
    return out


def asr_columns(methods: Sequence[str]) -> list[str]:
    """The per-scene columns of the metric, in order."""
    return [f"{s}_{k}" for s in asr_signals(methods) for k in ASR_SCORES]


def score_columns(signal: str, score: AsrScore) -> dict[str, float]:
    """``{"<signal>_keyword_accuracy": ..., ...}`` of one score."""
    return {f"{signal}_{k}": float(getattr(score, k)) for k in ASR_SCORES}


def study_utterances(plan, n_samples: int, max_delay: int) -> dict[str, list[Utterance]]:
    """The utterances of every target source, those ending inside the signals.

    Parameters
    ----------
    plan : StudyPlan
    n_samples : int
        Length of the scored signals.
    max_delay : int
        Largest direct-path delay (samples) of a target through any channel.

    Raises
    ------
    ValueError
        For speech without transcripts (:func:`sim.asr.transcript`; names the file), or
        when no utterance fits (a longer ``speech.duration_s`` is needed).
    """
    out = {}
    for name in sorted({s.target for s in plan.scenes}):
        utts = target_utterances(plan.speech[name], plan.fs, plan.duration_s,
                                 seed=plan.speech_seeds[name])
        fit = [u for u in utts if u.stop + max_delay <= n_samples]
        if not fit:
            raise ValueError(f"speech of source {name!r}: no utterance ends inside the "
                             f"{n_samples / plan.fs:.2f} s signals after the "
                             f"{max_delay / plan.fs * 1e3:.0f} ms delay of the channels; "
                             "set a longer speech.duration_s (or quick_duration_s)")
        out[name] = fit
    return out


def check_study_transcripts(plan) -> None:
    """Fail before any expensive work when a target's speech lacks transcripts."""
    for name in sorted({s.target for s in plan.scenes}):
        check_transcripts(plan.speech[name])


# =====================================================================================
# reports
# =====================================================================================
def asr_table(scenes: pd.DataFrame, methods: Sequence[str]) -> pd.DataFrame:
    """Long form of ``asr.csv``: ``theta_int_deg, target_azimuth_deg, signal,
    keyword_accuracy, word_accuracy, wer`` (means over the interferer positions)."""
    keys = ["theta_int_deg", "target_azimuth_deg"]
    means = scenes.groupby(keys, sort=False)[asr_columns(methods)].mean().reset_index()
    means = means.sort_values(keys, ascending=[False, True], kind="stable")
    rows = []
    for _, r in means.iterrows():
        for s in asr_signals(methods):
            rows.append({"theta_int_deg": r.theta_int_deg,
                         "target_azimuth_deg": r.target_azimuth_deg, "signal": s,
                         **{k: r[f"{s}_{k}"] for k in ASR_SCORES}})
    return pd.DataFrame(rows, columns=keys + ["signal", *ASR_SCORES])


def _label(signal: str) -> str:
    if signal == "dry":
        return "dry speech"
    if signal.endswith("target_image"):
        ch = signal[: -len("_target_image")] or "input"
        return f"{method_label(ch)}, target alone"
    return method_label(signal)


def asr_markdown(table: pd.DataFrame, methods: Sequence[str]) -> str:
    """Keyword / word accuracy per target azimuth and signal, in %, as Markdown."""
    sigs = asr_signals(methods)
    lines = ["# Speech recognition per target azimuth", "",
             "Keyword accuracy (letter and digit) / word accuracy in %, recognised with "
             "pocketsphinx and the GRID grammar; mean over the interferer azimuths. "
             "'target alone': the target image without the interferer (a ceiling).", ""]
    for theta, part in table.groupby("theta_int_deg", sort=False):
        lines += [f"## theta_int = {theta:g} deg", "",
                  "| target azimuth / deg | " + " | ".join(_label(s) for s in sigs) + " |",
                  "| " + " | ".join(["---:"] * (len(sigs) + 1)) + " |"]
        for az, rows in part.groupby("target_azimuth_deg", sort=False):
            r = rows.set_index("signal")
            lines.append(f"| {az:g} | " + " | ".join(
                f"{100 * r.loc[s, 'keyword_accuracy']:.1f} / "
                f"{100 * r.loc[s, 'word_accuracy']:.1f}" for s in sigs) + " |")
        m = part.groupby("signal", sort=False)[["keyword_accuracy", "word_accuracy"]].mean()
        lines.append("| **mean** | " + " | ".join(
            f"**{100 * m.loc[s, 'keyword_accuracy']:.1f} / "
            f"{100 * m.loc[s, 'word_accuracy']:.1f}**" for s in sigs) + " |")
        lines.append("")
    return "\n".join(lines)


def asr_figure(table: pd.DataFrame, methods: Sequence[str], path: Path, title: str) -> None:
    """Keyword accuracy per target azimuth: bars for the input and each method, markers
    for the ceilings (the target alone through each channel, and the dry speech)."""
    chans = channels(methods)
    thetas = list(dict.fromkeys(table.theta_int_deg))
    plt, fig, row = theta_panels(len(thetas))
    width = 0.8 / len(chans)
    for ax, theta in zip(row, thetas):
        part = table[table.theta_int_deg == theta]
        azs = list(dict.fromkeys(part.target_azimuth_deg))
        x = np.arange(len(azs))
        kw = part.set_index(["target_azimuth_deg", "signal"])["keyword_accuracy"] * 100
        for k, c in enumerate(chans):
            xc = x + (k - (len(chans) - 1) / 2) * width
            ax.bar(xc, [kw[(a, c)] for a in azs], width, color=method_colour(c),
                   edgecolor="k", linewidth=0.4, label=method_label(c))
            ax.plot(xc, [kw[(a, image_signal(c))] for a in azs], linestyle="none",
                    marker="v", markersize=6, markeredgecolor="k", markeredgewidth=0.5,
                    color=method_colour(c), label=f"{method_label(c)}, target alone")
        ax.plot(x, [kw[(a, "dry")] for a in azs], linestyle="none", marker="_",
                markersize=28, markeredgewidth=1.5, color="k", label="dry speech")
        ax.set_xticks(x, [f"{a:g}" for a in azs])
        ax.set_xlabel("target azimuth / deg")
        ax.set_title(f"theta_int = {theta:g} deg")
        ax.set_ylim(0, 105)
        ax.grid(axis="y", alpha=0.3)
    row[0].set_ylabel("keyword accuracy / %")
    handles, labels = row[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", fontsize=8, ncol=len(chans) + 1,
               frameon=False)
    fig.suptitle(title + "  (bars: mean over interferer azimuths; markers: ceilings)",
                 fontsize=9)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)
