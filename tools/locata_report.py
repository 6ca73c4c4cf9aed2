"""The committed report of the LOCATA-style tasks, made from a run's CSVs.

``python -m sim.localize tasks SCENARIO --out DIR --mismatch`` leaves in ``DIR``
``locata_realisations.csv`` (one row per task, method, mismatch and realisation:
LOCATA's measures of that render, :mod:`sim.locata.task_runs`) and ``locata.csv``
(each measure's mean over the realisations with its 95 % t interval). This tool copies
both into ``reports/localisation/`` (the rows of several such folders together, e.g.
runs of other methods) and writes, from them only,

* ``locata_tasks.md``: the measures of every task and method with their intervals, on
  the nominal head and under every model mismatch, and the summary over the tasks;
* ``locata_mismatch.csv``: per method and mismatch, each measure's mean over the
  tasks, its 95 % t interval over the realisations, and the paired change from the
  nominal head (per realisation: mismatched minus nominal, the same speech, tail and
  positions), against the size of the mismatch (rms microphone displacement, mm);
* ``locata_mismatch.png``: that change of OSPA and of the azimuth error against the
  size of the mismatch, one colour per method.

The mean over the tasks is taken per realisation before the interval: realisation
``r`` of every task draws from the same derived seed, so the realisations, not the
tasks, are the independent units. Run from the repository root::

    PYTHONPATH=. python tools/locata_report.py DIR [DIR ...] [--reports reports/localisation]
        [--name locata_tasks] [--command "the command that made DIR"] [--scenario YAML]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from sim.localize.registry import LOCALIZERS
from sim.locata.task_runs import MEASURES
from sim.stats import mean_interval

__all__ = ["LABELS", "interval_text", "mismatch_summary", "tasks_table", "mismatch_table",
           "findings", "task_lines", "report_markdown", "plot_mismatch", "main"]

#: Column headers of the measures, in the order of the tables.
LABELS = {"ospa_p1_deg": "OSPA p=1 (deg)", "ospa_p5_deg": "OSPA p=5 (deg)",
          "probability_of_detection": "P(detection)",
          "false_alarm_rate_hz": "false alarms (1/s)", "track_latency_s": "latency (s)",
          "swap_rate_hz": "swaps (1/s)", "fragmentation_rate_hz": "fragmentation (1/s)",
          "azimuth_error_deg": "azimuth error (deg)",
          "theta_error_deg": "elevation error (deg)"}
#: The measures in the order of the tables' columns.
MEASURES_ORDER = tuple(LABELS)
#: Measures of the mismatch summary (the errors and the detection).
SUMMARY = ("ospa_p1_deg", "ospa_p5_deg", "azimuth_error_deg", "theta_error_deg",
           "probability_of_detection", "false_alarm_rate_hz")
_DIGITS = {"probability_of_detection": 3}
_MARKERS = ("o", "s", "^", "v", "D", "P", "X")


def interval_text(est: float, low: float, high: float, nd: int = 2) -> str:
    """``"0.43 [0.26, 0.60]"``; the estimate alone where there is no interval (fewer
    than two finite values), ``"n/a"`` where there is no estimate."""
    if not np.isfinite(est):
        return "n/a"
    if not (np.isfinite(low) and np.isfinite(high)):
        return f"{est:.{nd}f} (no interval)"
    return f"{est:.{nd}f} [{low:.{nd}f}, {high:.{nd}f}]"


def _cell(row, m: str) -> str:
    return interval_text(row[m], row[f"{m}_ci95_low"], row[f"{m}_ci95_high"],
                         _DIGITS.get(m, 2))


def tasks_table(iv: pd.DataFrame, mismatch: str | None = "none") -> str:
    """Markdown table of ``locata.csv``: one row per task and method (of ``mismatch``;
    None: every mismatch, with its size), every measure with its interval."""
    rows = iv if mismatch is None else iv[iv.mismatch == mismatch]
    rows = rows.sort_values("task", kind="stable")      # the methods in the rows' order
    head = ["task", "method"] + ([] if mismatch is not None else
                                 ["mismatch", "rms mic displacement (mm)"])
    head += [LABELS[m] for m in MEASURES_ORDER]
    out = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    for _, r in rows.iterrows():
        cells = [str(int(r.task)), r.method]
        if mismatch is None:
            cells += [r.mismatch, f"{r.mismatch_rms_mm:.1f}"]
        cells += [_cell(r, m) for m in MEASURES_ORDER]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def _per_realisation(runs: pd.DataFrame) -> dict[tuple, pd.DataFrame]:
    """``{(method, mismatch): DataFrame}`` of every measure's mean over the tasks (and
    the mismatch's size), indexed by realisation, in the order of ``runs``."""
    cols = [m for m in MEASURES if m in runs] + ["mismatch_rms_mm"]
    return {k: g.groupby("realisation")[cols].mean()
            for k, g in runs.groupby(["method", "mismatch"], sort=False)}


def mismatch_summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Per method and mismatch: each measure's mean over the tasks with its 95 % t
    interval over the realisations (``<m>``, ``<m>_ci95_low``, ``<m>_ci95_high``) and
    the paired change from the nominal head (``<m>_change``, ``..._change_ci95_low``,
    ``..._change_ci95_high``); ``tasks``, ``realisations`` and ``mismatch_rms_mm`` (the
    mean size of the mismatch)."""
    per = _per_realisation(runs)
    out = []
    for (method, mm), g in per.items():
        nominal = per.get((method, "none"))
        r = dict(method=method, mismatch=mm,
                 tasks=int(runs[(runs.method == method) & (runs.mismatch == mm)]
                           .task.nunique()),
                 realisations=len(g), mismatch_rms_mm=float(g.mismatch_rms_mm.mean()))
        for m in MEASURES:
            iv = mean_interval(g[m].dropna())
            r[m], r[f"{m}_ci95_low"], r[f"{m}_ci95_high"] = iv.estimate, iv.low, iv.high
            if nominal is not None:
                d = (g[m] - nominal[m].reindex(g.index)).dropna()
                iv = mean_interval(d)
                r[f"{m}_change"], r[f"{m}_change_ci95_low"], r[f"{m}_change_ci95_high"] = (
                    iv.estimate, iv.low, iv.high)
        out.append(r)
    return pd.DataFrame(out)


def mismatch_table(summary: pd.DataFrame) -> str:
    """Markdown table of :func:`mismatch_summary`: the errors and detection over the
    tasks, and the paired change of OSPA p=1 and of the azimuth error."""
    head = (["method", "tasks", "mismatch", "rms mic displacement (mm)"]
            + [LABELS[m] for m in SUMMARY]
            + ["change of OSPA p=1 (deg)", "change of azimuth error (deg)"])
    out = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    for _, r in summary.iterrows():
        cells = [r.method, str(int(r.tasks)), r.mismatch, f"{r.mismatch_rms_mm:.1f}"]
        cells += [_cell(r, m) for m in SUMMARY]
        for m in ("ospa_p1_deg", "azimuth_error_deg"):
            cells.append("0 (reference)" if r.mismatch == "none" else interval_text(
                r[f"{m}_change"], r[f"{m}_change_ci95_low"], r[f"{m}_change_ci95_high"]))
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def _pairs(methods) -> list[tuple[str, str]]:
    """(head-related, free-field) method pairs present: ``X`` and ``X_freefield``."""
    return [(m, f"{m}_freefield") for m in methods if f"{m}_freefield" in methods]


def findings(runs: pd.DataFrame, summary: pd.DataFrame) -> list[str]:
    """Sentences computed from the tables."""
    lines = []
    per = _per_realisation(runs)
    methods = list(dict.fromkeys(runs.method))
    for hr, ff in _pairs(methods):
        for mm in dict.fromkeys(runs.mismatch):
            if (hr, mm) not in per or (ff, mm) not in per:
                continue
            d = per[(hr, mm)]["ospa_p1_deg"] - per[(ff, mm)]["ospa_p1_deg"]
            iv = mean_interval(d.dropna())
            side = ("lower" if iv.high < 0 else "higher" if iv.low > 0 else
                    "not different (the interval holds 0)") if np.isfinite(iv.low) else \
                "(no interval)"
            lines.append(f"- `{hr}` minus `{ff}`, OSPA p=1 over the tasks, mismatch "
                         f"`{mm}`: {interval_text(iv.estimate, iv.low, iv.high)} deg, "
                         f"paired per realisation: head-related {side}.")
    for method, g in summary[summary.mismatch != "none"].groupby("method", sort=False):
        if "ospa_p1_deg_change" not in g or g.ospa_p1_deg_change.isna().all():
            continue
        w = g.loc[g.ospa_p1_deg_change.idxmax()]
        lines.append(f"- `{method}`: the largest change of OSPA p=1 is under `{w.mismatch}` "
                     f"({w.mismatch_rms_mm:.1f} mm rms): "
                     f"{interval_text(w.ospa_p1_deg_change, w.ospa_p1_deg_change_ci95_low, w.ospa_p1_deg_change_ci95_high)}"
                     f" deg, azimuth error "
                     f"{interval_text(w.azimuth_error_deg_change, w.azimuth_error_deg_change_ci95_low, w.azimuth_error_deg_change_ci95_high)}"
                     " deg.")
    return lines


def task_lines(scenario) -> list[str]:
    """What each task of a scenario's ``localization`` section poses, one line each."""
    out = []
    for t in scenario.localization.tasks:
        what = [f"{len(t.sources)} talker{'s' if len(t.sources) > 1 else ''} "
                f"({', '.join(t.sources)})", "moving" if t.moving_sources else "static"]
        what.append("the head turning and walking" if t.moving_head else "the head still")
        out.append(f"- task {t.task}: {', '.join(what)}")
    return out


def report_markdown(iv: pd.DataFrame, runs: pd.DataFrame, summary: pd.DataFrame,
                    command: str | None = None, scenario=None) -> str:
    """The Markdown report (every number from ``iv``, ``runs`` and ``summary``;
    ``scenario``: the run's, for what each task poses)."""
    n_r = sorted(set(int(x) for x in iv.realisations))
    tasks = sorted(set(int(x) for x in runs.task))
    dur = sorted(set(float(x) for x in runs.duration_s)) if "duration_s" in runs else []
    parts = ["# LOCATA-style tasks: LOCATA's measures over realisations\n",
             (f"{'/'.join(f'{d:g}' for d in dur)} s of speech per task and realisation. "
              if dur else "") +
             f"Tasks {', '.join(map(str, tasks))}; methods "
             f"{', '.join(f'`{m}`' for m in dict.fromkeys(runs.method))}; mismatches "
             f"{', '.join(f'`{m}`' for m in dict.fromkeys(runs.mismatch))}; "
             f"{'/'.join(map(str, n_r))} realisations (speech, diffuse tail, talker "
             "positions) per cell; the number of talkers is estimated, never given. Each "
             "value: the mean over the realisations and its 95 % Student t interval "
             "(it holds the mean over new draws of speech, tail and positions; it does "
             "not cover other voices than the scenario's two). Mismatch: the room renders "
             "with the perturbed head, the head-related localisers use the nominal one; "
             "the free-field methods use no head. Made by `tools/locata_report.py` from "
             "`locata_tasks.csv` and `locata_tasks_realisations.csv`.\n"]
    if command:
        parts.append(f"Run: `{command}`\n")
    if scenario is not None:
        parts.append("\n".join(task_lines(scenario)) + "\n")
    if max(n_r) < 2:
        parts.append("One realisation: no interval is stated.\n")
    parts += ["## Nominal head\n", tasks_table(iv, "none"),
              "\n## Over the tasks, against the size of the mismatch\n",
              "Mean over the tasks per realisation, 95 % t interval over the "
              "realisations; the change is paired (mismatched minus nominal on the same "
              "realisation).\n\n", mismatch_table(summary), "\n## Findings\n",
              "\n".join(findings(runs, summary)) + "\n",
              "\n## Every task, method and mismatch\n", tasks_table(iv, None)]
    return "\n".join(p.rstrip("\n") + "\n" for p in parts)


def plot_mismatch(path, summary: pd.DataFrame) -> Path:
    """Paired change of OSPA p=1 and of the azimuth error (deg, with the 95 % interval)
    against the rms microphone displacement (mm), one colour per method."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), constrained_layout=True)
    methods = list(dict.fromkeys(summary.method))
    kinds = list(dict.fromkeys(summary.mismatch))
    marker = {k: _MARKERS[i % len(_MARKERS)] for i, k in enumerate(kinds)}
    colour = {m: LOCALIZERS[m].colour if m in LOCALIZERS else f"C{i}"
              for i, m in enumerate(methods)}
    for i, method in enumerate(methods):
        dx = (i - (len(methods) - 1) / 2) * 0.15                  # side by side
        for _, r in summary[summary.method == method].iterrows():
            for ax, m in zip(axes, ("ospa_p1_deg", "azimuth_error_deg")):
                y = r[f"{m}_change"]
                err = [[y - r[f"{m}_change_ci95_low"]], [r[f"{m}_change_ci95_high"] - y]]
                ax.errorbar(r.mismatch_rms_mm + dx, y, yerr=np.nan_to_num(err),
                            fmt=marker[r.mismatch], color=colour[method], capsize=3)
    for ax, what in zip(axes, ("OSPA p=1", "azimuth error")):
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel("rms microphone displacement of the rendering head (mm)")
        ax.set_ylabel(f"change of {what} from the nominal head (deg)")
        ax.grid(alpha=0.3)
    handles = [Line2D([], [], color=colour[m], marker="o", ls="", label=m) for m in methods]
    axes[0].legend(handles=handles, title="method (mean over tasks, 95 % interval)",
                   fontsize=8, loc="upper left")
    handles = [Line2D([], [], color="0.3", marker=marker[k], ls="", label=k) for k in kinds]
    axes[1].legend(handles=handles, title="mismatch", fontsize=8, loc="upper left")
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="tools/locata_report.py", description=__doc__.split(
        "\n")[0])
    p.add_argument("run", nargs="+", help="output folder(s) of python -m sim.localize "
                   "tasks (several: their rows together, e.g. other methods)")
    p.add_argument("--reports", default="reports/localisation",
                   help="folder of the report (default reports/localisation)")
    p.add_argument("--name", default="locata_tasks",
                   help="stem of the report files (default locata_tasks)")
    p.add_argument("--command", default=None, help="the command that made RUN (quoted "
                   "in the report; default: none)")
    p.add_argument("--scenario", default=None, help="the run's scenario YAML (what each "
                   "task poses goes in the report; default: not stated)")
    a = p.parse_args(argv)
    runs_dirs, rep = [Path(r) for r in a.run], Path(a.reports)
    scenario = None
    if a.scenario is not None:
        from sim.scenario import ScenarioError, load_scenario
        try:
            scenario = load_scenario(a.scenario)
        except (ScenarioError, OSError, ValueError) as e:
            print(f"tools/locata_report.py: --scenario {a.scenario}: {e}".splitlines()[0],
                  file=sys.stderr)
            return 2
        if scenario.localization is None:
            print(f"tools/locata_report.py: --scenario {a.scenario} has no 'localization' "
                  "section; pass the scenario of the run", file=sys.stderr)
            return 2
    for run in runs_dirs:
        for f in ("locata.csv", "locata_realisations.csv"):
            if not (run / f).is_file():
                print(f"tools/locata_report.py: {run / f} is missing; pass the --out folder "
                      "of a finished `python -m sim.localize tasks` run", file=sys.stderr)
                return 2
    iv = pd.concat([pd.read_csv(r / "locata.csv") for r in runs_dirs], ignore_index=True)
    runs = pd.concat([pd.read_csv(r / "locata_realisations.csv") for r in runs_dirs],
                     ignore_index=True)
    key = ["task", "method", "mismatch", "realisation"]
    if runs.duplicated(key).any():
        k = runs[runs.duplicated(key)].iloc[0]
        print(f"tools/locata_report.py: task {k.task}, method {k.method}, mismatch "
              f"{k.mismatch}, realisation {k.realisation} is in more than one of "
              f"{', '.join(a.run)}; pass folders of different tasks or methods",
              file=sys.stderr)
        return 2
    rep.mkdir(parents=True, exist_ok=True)
    iv.to_csv(rep / f"{a.name}.csv", index=False, float_format="%.5f")
    runs.to_csv(rep / f"{a.name}_realisations.csv", index=False, float_format="%.5f")
    iv = pd.read_csv(rep / f"{a.name}.csv")
    runs = pd.read_csv(rep / f"{a.name}_realisations.csv")
    summary = mismatch_summary(runs)
    summary.to_csv(rep / "locata_mismatch.csv", index=False, float_format="%.5f")
    plot_mismatch(rep / "locata_mismatch.png", summary)
    (rep / f"{a.name}.md").write_text(report_markdown(iv, runs, summary, a.command,
                                                      scenario),
                                      encoding="utf-8")
    print(f"wrote {rep}/{a.name}.csv, {a.name}_realisations.csv, {a.name}.md, "
          "locata_mismatch.csv, locata_mismatch.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
