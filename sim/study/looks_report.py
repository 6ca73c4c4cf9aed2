"""The report of a static study with several looks (``study.looks``), side by side.

* ``<look>/`` -- the full study report of each look (``oracle``: at the true
  target direction; ``estimated``: at the direction localised from the scene's mixture,
  :mod:`sim.evaluate.looks`), as :func:`sim.study.report.write_report` writes it;
* ``fwsegsnr.csv`` -- the summary table of every look, with a ``look`` column;
* ``asr.csv`` -- likewise, where the study scores speech recognition (per target and
  interferer height, with its bootstrap interval by utterance,
  :func:`sim.evaluate.asr.asr_table`);
* ``asr_look_differences.csv`` -- there, each channel's keyword accuracy under each
  look against the oracle's, scene-paired (:func:`asr_look_differences`);
* ``results.csv`` -- one row per (scene, look);
* ``doa_errors.csv`` -- one row per scene: the true target direction, the chosen look
  and its rounding the design used, the errors, the number of talkers detected, the
  target selection policy and ``selected_role`` (the talker the look is on: ``target``,
  ``interferer`` or ``none``; :data:`sim.evaluate.looks.DOA_COLUMNS`);
* ``looks.md`` -- per method, the mean fwSegSNR of each look, the mean paired
  difference from the oracle look with its 95 % interval over the repetitions, paired
  (none with one repetition), the DOA error distribution and the difference split by the
  size of the error, what the robot was given (the target selection policy, the number
  of talkers estimated or known) and the share of scenes steered at the wrong talker
  (every scene is in the gain tables, those too); with recognition, the keyword
  accuracies and their paired difference too.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from sim.evaluate.asr import asr_table
from sim.evaluate.looks import ROLE_GATE_DEG
from sim.evaluate.tables import summary_table
from sim.localize.selection import policy_label, selection_name
from sim.stats import mean_interval
from sim.study.report import write_report

__all__ = ["looks_table", "paired_differences", "asr_look_differences", "doa_summary",
           "selection_summary", "write_looks_report"]

#: DOA error thresholds of the report's distribution and split, deg.
ERROR_BINS_DEG = (2.0, 5.0, 10.0, 20.0)
_KEYS = ["theta_int_deg", "target_azimuth_deg", "interferer_azimuth_deg"]


def _keys(df: pd.DataFrame) -> list[str]:
    """A scene's keys in ``df``: its repetition (where the study repeats) and the grid."""
    return [k for k in ("repetition", *_KEYS) if k in df]


def looks_table(tables: dict) -> pd.DataFrame:
    """One scene table per look ``{look: DataFrame}`` as one table with a ``look``
    column after the scene's keys."""
    parts = []
    for look, df in tables.items():
        d = df.copy()
        d.insert(len(_keys(d)), "look", look)
        parts.append(d)
    return pd.concat(parts, ignore_index=True)


def _look(scenes: pd.DataFrame, look: str) -> pd.DataFrame:
    return scenes[scenes.look == look].drop(columns="look").reset_index(drop=True)


def paired_differences(scenes: pd.DataFrame, methods, reference: str = "oracle", *,
                       column: str = "{}_db", unit: str = "db") -> pd.DataFrame:
    """Per (look other than ``reference``, channel): mean score of both, the mean
    scene-paired difference, its sample std over the scenes, its 95 % t interval over
    the repetitions, and the scenes and repetitions.

    The scenes of one repetition share its speech, tail and draws, so they are not
    independent: the unit is the repetition. Each repetition's mean of the
    scene-paired differences is one value, and the interval is
    :func:`sim.stats.mean_interval` of those (paired: both looks render the same
    repetition's scenes). One repetition gives no interval (NaN bounds).

    ``column``: the scene table's column of a channel's score (default its fwSegSNR,
    ``<channel>_db``; ``"{}_keyword_accuracy"``: its keyword accuracy); ``unit``: the
    suffix of the output's score columns (``difference_<unit>``, ...)."""
    keys = _keys(scenes)
    ref = _look(scenes, reference).set_index(keys)
    reps = (ref.index.get_level_values("repetition") if "repetition" in keys
            else np.zeros(len(ref), dtype=int))
    rows = []
    for look in [m for m in scenes.look.unique() if m != reference]:
        other = _look(scenes, look).set_index(keys).loc[ref.index]
        for ch in ["input", *methods]:
            r, o = ref[column.format(ch)], other[column.format(ch)]
            d = (o - r).to_numpy()
            per_rep = pd.Series(d).groupby(np.asarray(reps)).mean().to_numpy()
            iv = mean_interval(per_rep)
            rows.append({"look": look, "channel": ch, "n_scenes": int(d.size),
                         "n_repetitions": int(per_rep.size),
                         f"reference_{unit}": float(r.mean()),
                         f"steered_{unit}": float(o.mean()),
                         f"difference_{unit}": float(d.mean()),
                         f"difference_std_{unit}": float(d.std(ddof=1)) if d.size > 1 else 0.0,
                         f"ci95_low_{unit}": iv.low,
                         f"ci95_high_{unit}": iv.high,
                         f"reference_std_{unit}": float(r.std(ddof=1))})
    return pd.DataFrame(rows)


def _interval_cell(low: float, high: float, scale: float = 1.0, nd: int = 2) -> str:
    """``[low, high]`` or ``n/a (one repetition)`` where there is no interval."""
    if not (np.isfinite(low) and np.isfinite(high)):
        return "n/a (one repetition)"
    return f"[{scale * low:+.{nd}f}, {scale * high:+.{nd}f}]"


def asr_look_differences(scenes: pd.DataFrame, methods) -> pd.DataFrame:
    """Keyword accuracy (fraction) of each channel under every look against the oracle
    look, scene-paired (:func:`paired_differences` of
    ``<channel>_keyword_accuracy``): both looks recognise the same utterances of
    the same scene, so only the look differs. The interval is over the repetitions
    (:func:`paired_differences`); none with one repetition."""
    return paired_differences(scenes, methods, column="{}_keyword_accuracy", unit="kwa")


def _asr_lines(scenes, methods) -> list[str]:
    d = asr_look_differences(scenes, methods)
    lines = ["Keyword accuracy (%) with each look, and the scene-paired difference "
             "(estimated - oracle, percentage points) with its 95 % t interval over the "
             "repetitions, paired (`asr_look_differences.csv`; per target: "
             "`asr.csv`):", "",
             "| channel | scenes | repetitions | oracle | estimated | difference | "
             "95 % interval |", "| --- | ---: | ---: | ---: | ---: | ---: | --- |"]
    for _, r in d.iterrows():
        lines.append(f"| {r.channel} | {r.n_scenes} | {r.n_repetitions} | "
                     f"{100 * r.reference_kwa:.1f} | "
                     f"{100 * r.steered_kwa:.1f} | {100 * r.difference_kwa:+.1f} | "
                     f"{_interval_cell(r.ci95_low_kwa, r.ci95_high_kwa, 100, 1)} |")
    return lines + [""]


def doa_summary(doa: pd.DataFrame) -> dict:
    """Median, 90th percentile and largest target error (deg) and the scenes within
    each of :data:`ERROR_BINS_DEG`."""
    e = doa.error_deg.to_numpy()
    return dict(n=int(e.size), median=float(np.median(e)),
                p90=float(np.percentile(e, 90)), max=float(e.max()),
                within={b: int((e <= b).sum()) for b in ERROR_BINS_DEG})


def selection_summary(doa: pd.DataFrame) -> dict:
    """Scenes, and the share (%) whose look is on the ``target``, the ``interferer`` and
    ``none`` of the talkers (``selected_role`` of ``doa_errors.csv``)."""
    n = len(doa)
    roles = doa.selected_role.value_counts()
    return dict(n=n, **{r: 100.0 * int(roles.get(r, 0)) / n
                        for r in ("target", "interferer", "none")})


def _selection_lines(doa: pd.DataFrame) -> list[str]:
    policy = str(doa.target_selection.iloc[0])
    count = str(doa.n_sources.iloc[0])
    s = selection_summary(doa)
    given = ("the true number of talkers (n_sources: known)" if count == "known" else
             "no count: the number of talkers is estimated from the votes (detected per "
             f"scene: median {doa.n_estimated.median():g}, range "
             f"{doa.n_estimated.min():g}-{doa.n_estimated.max():g})")
    return [f"What the robot is given: its own {doa.method.iloc[0]} estimates from the "
            f"mixture, the head's nominal transfer functions and {given}. Target "
            f"selection: {policy_label(policy)}.", "",
            f"Steered at the wrong talker: {s['interferer']:.1f} % of {s['n']} scenes on "
            f"the interferer, {s['none']:.1f} % on no talker (farther than "
            f"{ROLE_GATE_DEG:g} deg from "
            f"every one), {s['target']:.1f} % on the target (`selected_role` of "
            "`doa_errors.csv`). The gain tables above include every scene.", ""]


def _split_lines(scenes, doa, methods, look: str) -> list[str]:
    keys = _keys(scenes)
    ref = _look(scenes, "oracle").set_index(keys)
    est = _look(scenes, look).set_index(keys).loc[ref.index]
    err = doa.set_index(keys).loc[ref.index, "error_deg"].to_numpy()
    lines = ["| target error | scenes | " + " | ".join(f"{m} difference / dB"
                                                     for m in methods) + " |",
             "| --- | ---: |" + " ---: |" * len(methods)]
    edges = (0.0, *ERROR_BINS_DEG, np.inf)
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (err > lo) & (err <= hi) if lo > 0 else err <= hi
        if not sel.any():
            continue
        diffs = [float((est[f"{m}_db"] - ref[f"{m}_db"]).to_numpy()[sel].mean())
                 for m in methods]
        name = f"<= {hi:g} deg" if lo == 0 else (f"> {lo:g} deg" if np.isinf(hi)
                                                 else f"{lo:g}-{hi:g} deg")
        lines.append(f"| {name} | {int(sel.sum())} | "
                     + " | ".join(f"{d:+.2f}" for d in diffs) + " |")
    return lines


def looks_markdown(scenes, doa, methods, name: str) -> str:
    """``looks.md``: the oracle look against the estimated ones (see the module
    docstring)."""
    lines = [f"# Steering from estimates, scenario {name}", ""]
    if "oracle" not in set(scenes.look):
        lines += ["Only estimated looks were run: no oracle to compare with.", ""]
    else:
        pd_ = paired_differences(scenes, methods)
        lines += ["Mean fwSegSNR over the scenes (dB), oracle and estimated looks, and "
                  "the scene-paired difference (estimated - oracle) with its 95 % t interval "
                  "over the repetitions (each repetition's mean difference one value, "
                  "paired; none with one repetition); `oracle std` is the oracle's spread "
                  "over the scenes.", "",
                  "| channel | scenes | repetitions | oracle | estimated | difference | "
                  "95 % interval | oracle std |",
                  "| --- | ---: | ---: | ---: | ---: | ---: | --- | ---: |"]
        for _, r in pd_.iterrows():
            lines.append(f"| {r.channel} | {r.n_scenes} | {r.n_repetitions} | "
                         f"{r.reference_db:.2f} | "
                         f"{r.steered_db:.2f} | {r.difference_db:+.2f} | "
                         f"{_interval_cell(r.ci95_low_db, r.ci95_high_db)} | "
                         f"{r.reference_std_db:.2f} |")
        lines += ["", "The difference by the size of the target's DOA error:", ""]
        lines += _split_lines(scenes, doa, methods, "estimated") + [""]
        if f"{methods[0]}_keyword_accuracy" in scenes:
            lines += _asr_lines(scenes, methods)
    s = doa_summary(doa)
    within = ", ".join(f"{v} within {k:g} deg" for k, v in s["within"].items())
    lines += [f"Look error (the chosen look to the true target, {doa.method.iloc[0]}, great "
              f"circle, {s['n']} scenes): "
              f"median {s['median']:.2f} deg, 90th percentile {s['p90']:.2f} deg, largest "
              f"{s['max']:.2f} deg; {within}. Per scene: `doa_errors.csv`.", ""]
    lines += _selection_lines(doa)
    return "\n".join(lines)


def write_looks_report(result, out_dir) -> list[Path]:
    """Write the report files of a study with a ``look`` column (see the module
    docstring); returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plan, scenes = result.plan, result.scenes
    looks = list(dict.fromkeys(scenes.look))
    files = []
    summ = [summary_table(_look(scenes, m), plan.methods, plan.metrics)
            .drop(columns=["n_interferer_positions"]).assign(look=m) for m in looks]
    tables = {"fwsegsnr.csv": pd.concat(summ, ignore_index=True), "results.csv": scenes}
    if "asr" in plan.metrics:
        tables["asr.csv"] = pd.concat([asr_table(_look(result.asr_utterances, m),
                                                 plan.methods, plan.seed)
                                       .assign(look=m) for m in looks], ignore_index=True)
        if "oracle" in looks and len(looks) > 1:
            tables["asr_look_differences.csv"] = asr_look_differences(
                scenes, plan.methods)
    if result.doa is not None:
        tables["doa_errors.csv"] = result.doa
        sel = selection_name(str(result.doa.target_selection.iloc[0]))
        for fname in ("fwsegsnr.csv", "asr.csv"):        # what the estimated rows were given
            if fname in tables:
                t = tables[fname]
                t["target_selection"] = np.where(t.look == "estimated", sel, "")
    for fname, df in tables.items():
        if "look" in df and fname != "results.csv":
            df = df[["look"] + [c for c in df.columns if c != "look"]]
        p = out / fname
        df.to_csv(p, index=False, float_format="%.6f")
        files.append(p)
    if result.doa is not None:
        p = out / "looks.md"
        p.write_text(looks_markdown(scenes, result.doa, plan.methods, plan.name))
        files.append(p)
    # the side-by-side tables above first, then each look's full report (figures, page,
    # audio through that look's own designs): a failure there keeps the tables
    look_files = []
    for look in looks:
        utts = None if result.asr_utterances is None else _look(result.asr_utterances, look)
        audio = getattr(result, "look_audio", {}).get(look, result.audio)
        look_files += write_report(replace(result, scenes=_look(scenes, look),
                                           asr_utterances=utts, audio=audio), out / look)
    return look_files + files
