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
``<signal>_wer`` (fractions) and ``asr_n_utterances``; :func:`asr_table` averages them
over the interferer positions and the repetitions into the long form of ``asr.csv``.

Within one repetition every scene of a target source scores the same utterances (the
target's dry signal is one per source name); each repetition draws new ones (its own
speech seed). So the independent material of a row is the distinct utterances, summed
over the repetitions (``n_utterances``), and the Wilson interval of the keyword
accuracy counts two keywords (letter, digit) per distinct utterance, with the mean
accuracy over the row's scenes. Differences between signals are paired by repetition
(the same utterances and scenes): the t interval over the repetitions of each
repetition's mean difference (:func:`asr_differences`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from beamforming.colours import method_colour, method_label
from sim.asr import AsrScore, Utterance, check_transcripts, target_utterances
from sim.stats import mean_interval, proportion_interval
from sim.study.tables import KEYS, channels, theta_panels

__all__ = ["ASR_SCORES", "asr_columns", "asr_figure", "asr_markdown", "asr_signals",
           "asr_table", "asr_differences", "check_study_transcripts",
           "N_UTTERANCES", "image_signal", "score_columns",
           "study_utterances"]

#: The scores of every recognised signal (fractions; WER may exceed 1).
ASR_SCORES = ("keyword_accuracy", "word_accuracy", "wer")
#: Per-scene column: the utterances every signal of the scene was scored on.
N_UTTERANCES = "asr_n_utterances"
#: Keywords per GRID utterance (the letter and the digit).
KEYWORDS_PER_UTTERANCE = 2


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
    return [f"{s}_{k}" for s in asr_signals(methods) for k in ASR_SCORES] + [N_UTTERANCES]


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
def _distinct_utterances(part: pd.DataFrame) -> int:
    """Distinct utterances of a row's scenes: one set per repetition."""
    rep = part["repetition"] if "repetition" in part else pd.Series(0, index=part.index)
    return int(part[N_UTTERANCES].groupby(rep).first().sum())


def asr_table(scenes: pd.DataFrame, methods: Sequence[str]) -> pd.DataFrame:
    """Long form of ``asr.csv``: ``theta_int_deg, target_azimuth_deg, signal,
    keyword_accuracy, word_accuracy, wer`` (means over the interferer positions and
    the repetitions), ``n_utterances`` (distinct utterances scored) and the Wilson
    95 % interval of the keyword accuracy, ``ci95_low, ci95_high`` (see the module
    docstring)."""
    rows = []
    for (theta, az), part in scenes.groupby(KEYS, sort=False):
        n = _distinct_utterances(part)
        for s in asr_signals(methods):
            mean = {k: float(part[f"{s}_{k}"].mean()) for k in ASR_SCORES}
            trials = KEYWORDS_PER_UTTERANCE * n
            iv = proportion_interval(int(round(mean["keyword_accuracy"] * trials)), trials)
            rows.append({"theta_int_deg": theta, "target_azimuth_deg": az, "signal": s,
                         **mean, "n_utterances": n, "ci95_low": iv.low, "ci95_high": iv.high})
    out = pd.DataFrame(rows, columns=KEYS + ["signal", *ASR_SCORES, "n_utterances",
                                             "ci95_low", "ci95_high"])
    return out.sort_values(KEYS, ascending=[False, True], kind="stable").reset_index(drop=True)


def asr_differences(scenes: pd.DataFrame, methods: Sequence[str]) -> pd.DataFrame:
    """Keyword-accuracy differences between the signals (each method minus the input,
    and each later method minus each earlier one), per interferer elevation and over
    all scenes, with the paired 95 % interval: the t interval over the repetitions of
    each repetition's mean difference over its scenes.

    Columns ``condition, signal, minus, difference, ci95_low, ci95_high,
    n_repetitions, n_scenes``.
    """
    chans = channels(methods)
    pairs = [(b, a) for i, a in enumerate(chans) for b in chans[i + 1:]]
    conds = [(f"theta_int = {t:g} deg", scenes[scenes.theta_int_deg == t])
             for t in dict.fromkeys(scenes.theta_int_deg)] + [("all scenes", scenes)]
    rows = []
    for title, part in conds:
        rep = part["repetition"] if "repetition" in part else pd.Series(0, index=part.index)
        for b, a in pairs:
            d = (part[f"{b}_keyword_accuracy"] - part[f"{a}_keyword_accuracy"]).groupby(rep)
            iv = mean_interval(d.mean().to_numpy())
            rows.append({"condition": title, "signal": b, "minus": a,
                         "difference": float(part[f"{b}_keyword_accuracy"].mean()
                                             - part[f"{a}_keyword_accuracy"].mean()),
                         "ci95_low": iv.low, "ci95_high": iv.high, "n_repetitions": iv.n,
                         "n_scenes": len(part)})
    return pd.DataFrame(rows)


def _label(signal: str) -> str:
    if signal == "dry":
        return "dry speech"
    if signal.endswith("target_image"):
        ch = signal[: -len("_target_image")] or "input"
        return f"{method_label(ch)}, target alone"
    return method_label(signal)


def asr_markdown(table: pd.DataFrame, methods: Sequence[str],
                 differences: pd.DataFrame | None = None) -> str:
    """Keyword / word accuracy per target azimuth and signal, in %, as Markdown; with
    ``differences`` (:func:`asr_differences`) the paired differences too."""
    sigs = asr_signals(methods)
    lines = ["# Speech recognition per target azimuth", "",
             "Keyword accuracy (letter and digit) / word accuracy in %, recognised with "
             "pocketsphinx and the GRID grammar; mean over the interferer azimuths. "
             "'target alone': the target image without the interferer (a ceiling). "
             "[low, high]: the Wilson 95 % interval of the keyword accuracy over the "
             f"row's distinct utterances ({int(table.n_utterances.min())}.."
             f"{int(table.n_utterances.max())} per row, two keywords each).", ""]
    for theta, part in table.groupby("theta_int_deg", sort=False):
        lines += [f"## theta_int = {theta:g} deg", "",
                  "| target azimuth / deg | " + " | ".join(_label(s) for s in sigs) + " |",
                  "| " + " | ".join(["---:"] * (len(sigs) + 1)) + " |"]
        for az, rows in part.groupby("target_azimuth_deg", sort=False):
            r = rows.set_index("signal")
            lines.append(f"| {az:g} | " + " | ".join(
                f"{100 * r.loc[s, 'keyword_accuracy']:.1f} "
                f"[{100 * r.loc[s, 'ci95_low']:.0f}, {100 * r.loc[s, 'ci95_high']:.0f}] / "
                f"{100 * r.loc[s, 'word_accuracy']:.1f}" for s in sigs) + " |")
        m = part.groupby("signal", sort=False)[["keyword_accuracy", "word_accuracy"]].mean()
        lines.append("| **mean** | " + " | ".join(
            f"**{100 * m.loc[s, 'keyword_accuracy']:.1f} / "
            f"{100 * m.loc[s, 'word_accuracy']:.1f}**" for s in sigs) + " |")
        lines.append("")
    if differences is not None:
        lines += ["## Differences between signals", "",
                  "Keyword accuracy of one signal minus another's, percentage points, with "
                  "the paired 95 % interval (t over the repetitions; NaN for one).", "",
                  "| condition | signal | minus | difference / pp | 95 % interval / pp |",
                  "| --- | --- | --- | ---: | ---: |"]
        for r in differences.itertuples():
            lines.append(f"| {r.condition} | {_label(r.signal)} | {_label(r.minus)} | "
                         f"{100 * r.difference:+.1f} | [{100 * r.ci95_low:+.1f}, "
                         f"{100 * r.ci95_high:+.1f}] |")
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
