"""Write the tables of ``docs/measurements.md`` that report committed results.

Each such table sits between two markers in the page::

    <!-- table:NAME (written by tools/measurement_tables.py from REPORT) -->
    | ... |
    <!-- /table:NAME -->

and is made here from the committed reports (``reports/*.csv``), so the page reports
what the reports hold and nothing else. Run from the repository root:

    PYTHONPATH=. python tools/measurement_tables.py           # rewrite the tables in place
    PYTHONPATH=. python tools/measurement_tables.py --check   # exit 1 naming each stale table

``tests/test_docs.py`` runs the check, so a report made again without its table
rewritten fails the tests. Prose numbers outside the markers are the hand-measured ones
(timings, calibrations); they name the command that measured them.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pandas as pd

from beamforming.colours import method_label
from sim.evaluate.tables import PAPER

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "measurements.md"
MARKER = re.compile(r"(<!-- table:(?P<name>[a-z_]+) [^>]*-->\n)(?P<body>.*?)(<!-- /table:(?P=name) -->)",
                    re.S)


def _db(x: float, sign: bool = False) -> str:
    return f"{x:+.2f}" if sign else f"{x:.2f}"


def study_table(reports: Path) -> str:
    """fwSegSNR of the input and both designs, mean over the target azimuths, against the
    study's values (``reports/fwsegsnr.csv``; the study's from ``sim.evaluate.tables.PAPER``)."""
    df = pd.read_csv(reports / "fwsegsnr.csv")
    rows = ["| theta_int | input | RLSFI 1-D | RLSFI 2-D | 1-D gain | 2-D gain | study: input / 1-D / 2-D |",
            "| --- | ---: | ---: | ---: | ---: | ---: | --- |"]
    for theta, part in df.groupby("theta_int_deg", sort=False):
        m = part[["input_db", "rlsfi_1d_db", "rlsfi_2d_db"]].mean()
        paper = next(v for t, v in PAPER.items() if abs(t - theta) < 1.0)
        p = [sum(paper[c]) / len(paper[c]) for c in ("input", "rlsfi_1d", "rlsfi_2d")]
        rows.append(f"| {theta:g} deg | {_db(m.input_db)} dB | {_db(m.rlsfi_1d_db)} dB | "
                    f"{_db(m.rlsfi_2d_db)} dB | {_db(m.rlsfi_1d_db - m.input_db, True)} dB | "
                    f"{_db(m.rlsfi_2d_db - m.input_db, True)} dB | "
                    f"{p[0]:.2f} / {p[1]:.2f} / {p[2]:.2f} dB |")
    return "\n".join(rows) + "\n"


def baselines_table(reports: Path) -> str:
    """Mean fwSegSNR gain over the input of every method, over all scenes, per interferer
    elevation (``reports/baselines/fwsegsnr.csv``, the quick run)."""
    df = pd.read_csv(reports / "baselines" / "fwsegsnr.csv")
    methods = [c[:-3] for c in df.columns if c.endswith("_db") and not c.endswith(
        ("_std_db", "_min_db", "_max_db", "_low_db", "_high_db", "_si_sdr_db", "_drr_db",
         "_c50_db")) and c != "input_db"]
    gains = {m: df.groupby("theta_int_deg", sort=False).apply(
        lambda p, m=m: (p[f"{m}_db"] - p["input_db"]).mean(), include_groups=False)
        for m in methods}
    overall = {m: (df[f"{m}_db"] - df["input_db"]).mean() for m in methods}
    order = sorted(methods, key=lambda m: (m == "mvdr_oracle", -overall[m]))
    thetas = list(next(iter(gains.values())).index)
    rows = ["| method | " + " | ".join(f"theta_int {t:g} deg" for t in thetas) + " | all scenes |",
            "| --- | " + " | ".join("---:" for _ in thetas) + " | ---: |"]
    for m in order:
        rows.append(f"| {method_label(m)} (`{m}`) | " + " | ".join(
            f"{_db(gains[m][t], True)} dB" for t in thetas) + f" | {_db(overall[m], True)} dB |")
    return "\n".join(rows) + "\n"


def robustness_table(reports: Path) -> str:
    """Mean fwSegSNR gain per perturbation level and WNG bound, superdirective MVDR /
    RLSFI 2-D (``reports/robustness/robustness_summary.csv``)."""
    df = pd.read_csv(reports / "robustness" / "robustness_summary.csv")
    bounds = sorted(df.wng_db.unique())
    levels = list(dict.fromkeys(df.level))
    rows = ["| level | " + " | ".join(f"{b:+g} dB" for b in bounds) + " | best bound |",
            "| --- | " + " | ".join("---:" for _ in bounds) + " | ---: |"]
    for level in levels:
        part = df[df.level == level].set_index(["method", "wng_db"]).gain_db
        cells = [f"{_db(part['mvdr_superdirective', b], True)} / {_db(part['rlsfi_2d', b], True)}"
                 for b in bounds]
        best = max(bounds, key=lambda b: part["mvdr_superdirective", b])
        rows.append(f"| {level} | " + " | ".join(cells) + f" | {best:+g} dB |")
    return "\n".join(rows) + "\n"


def _first_table(report: Path, starts_with: str) -> str:
    """The first Markdown table of ``report`` whose header line starts with ``starts_with``."""
    lines = report.read_text(encoding="utf-8").splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith(starts_with)), None)
    if start is None:
        raise ValueError(f"{report}: no table starting {starts_with!r}")
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    return "\n".join(lines[start:end]) + "\n"


def variants_table(reports: Path) -> str:
    """The five source and room variants side by side (``reports/lab_variants.md``, written
    by ``python -m sim.study.variants --quick``)."""
    return _first_table(reports / "lab_variants.md", "| variant |")


def heads_table(reports: Path) -> str:
    """The EARS head against the old ``nao_like`` head and the study
    (``reports/head_comparison.md``, written by ``python -m sim.study.heads --quick``)."""
    return _first_table(reports / "head_comparison.md", "| quantity |")


def sensitivity_table(reports: Path) -> str:
    """Calibrated 2-D output and gain per source pattern and room at T60 0.4 s, and the
    T60 variants of the default room (``reports/lab_sensitivity.csv``)."""
    df = pd.read_csv(reports / "lab_sensitivity.csv")
    rows = ["| sources | room / m | volume / m^3 | T60 / s | input | 2-D | 2-D gain | 2-D - study | reproduces |",
            "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | :---: |"]
    for r in df.sort_values(["pattern", "t60_s", "volume_m3"]).itertuples():
        rows.append(f"| {r.pattern} | {r.room} | {r.volume_m3:.0f} | {r.t60_s:g} | "
                    f"{_db(r.input_cal_db)} | {_db(r.rlsfi_2d_cal_db)} | {_db(r.gain_2d_db, True)} | "
                    f"{_db(r.d_2d_db, True)} | {'yes' if r.reproduces else 'no'} |")
    return "\n".join(rows) + "\n"


_ASR_SIGNALS = [("dry", "dry speech"), ("target_image", "input, target alone"), ("input", "input"),
                ("rlsfi_1d", "RLSFI 1-D"), ("rlsfi_1d_target_image", "RLSFI 1-D, target alone"),
                ("rlsfi_2d", "RLSFI 2-D"), ("rlsfi_2d_target_image", "RLSFI 2-D, target alone")]


def asr_table(reports: Path) -> str:
    """Keyword accuracy in %, mean of the rows (range over the rows), per signal and
    interferer elevation (``reports/asr/asr.csv``)."""
    df = pd.read_csv(reports / "asr" / "asr.csv")
    rows = ["| theta_int | " + " | ".join(label for _, label in _ASR_SIGNALS) + " |",
            "| --- | " + " | ".join("---:" for _ in _ASR_SIGNALS) + " |"]
    for theta, part in df.groupby("theta_int_deg", sort=False):
        cells = []
        for signal, _ in _ASR_SIGNALS:
            kw = 100 * part[part.signal == signal].keyword_accuracy
            cells.append(f"{kw.mean():.0f} ({kw.min():.0f}-{kw.max():.0f})")
        rows.append(f"| {theta:g} deg | " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def asr_differences_table(reports: Path) -> str:
    """Paired keyword-accuracy differences in pp with their 95 % intervals
    (``reports/asr/asr_differences.csv``)."""
    df = pd.read_csv(reports / "asr" / "asr_differences.csv")
    pairs = list(dict.fromkeys(zip(df.signal, df.minus)))
    rows = ["| condition | " + " | ".join(f"{method_label(a)} minus {method_label(b)}"
                                          for a, b in pairs) + " |",
            "| --- | " + " | ".join("---:" for _ in pairs) + " |"]
    for condition, part in df.groupby("condition", sort=False):
        part = part.set_index(["signal", "minus"])
        cells = [f"{100 * part.difference[p]:+.0f} [{100 * part.ci95_low[p]:+.0f}, "
                 f"{100 * part.ci95_high[p]:+.0f}]" for p in pairs]
        rows.append(f"| {condition} | " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def design_table(reports: Path) -> str:
    """DI range over 300..5000 Hz at the design frequencies and the FIR filters' lowest WNG
    on the 4x denser grid, per design (``reports/design/*_measures.csv`` and
    ``*_measures_dense.csv``, written by ``make reports-design``)."""
    rows = ["| design | DI over 300..5000 Hz | lowest WNG of the FIR filters (4x denser grid) |",
            "| --- | ---: | ---: |"]
    for method in ("rlsfi_1d", "rlsfi_2d"):
        coarse = pd.read_csv(reports / "design" / f"{method}_measures.csv")
        dense = pd.read_csv(reports / "design" / f"{method}_measures_dense.csv")
        band = coarse[(coarse.freq_hz >= 300) & (coarse.freq_hz <= 5000)].di_fir_db
        rows.append(f"| {method_label(method)} | {band.min():.1f} .. {band.max():.1f} dB | "
                    f"{dense.wng_fir_db.min():.3f} dB |")
    return "\n".join(rows) + "\n"


def _locata(reports: Path, name: str) -> pd.DataFrame:
    return pd.read_csv(reports / "localisation" / name)


def locata_tasks_table(reports: Path) -> str:
    """LOCATA's measures of every task and method on the nominal head, each with its
    95 % interval over the realisations (``reports/localisation/locata_tasks.csv``,
    written by ``tools/locata_report.py``)."""
    from tools.locata_report import tasks_table

    return tasks_table(_locata(reports, "locata_tasks.csv"), "none")


def locata_mismatch_table(reports: Path) -> str:
    """The measures over the tasks per method and model mismatch, and their paired
    change from the nominal head (``reports/localisation/locata_mismatch.csv``)."""
    from tools.locata_report import mismatch_table

    return mismatch_table(_locata(reports, "locata_mismatch.csv"))


def locata_findings(reports: Path) -> str:
    """The sentences of ``tools/locata_report.py`` on the head-related against the
    free-field methods and on the largest mismatch, computed from
    ``reports/localisation/locata_tasks_realisations.csv``."""
    from tools.locata_report import findings

    return "\n".join(findings(_locata(reports, "locata_tasks_realisations.csv"),
                              _locata(reports, "locata_mismatch.csv"))) + "\n"


#: name -> (function, the report it reads, relative to reports/)
TABLES = {
    "study": (study_table, "fwsegsnr.csv"),
    "baselines": (baselines_table, "baselines/fwsegsnr.csv"),
    "robustness": (robustness_table, "robustness/robustness_summary.csv"),
    "variants": (variants_table, "lab_variants.md"),
    "sensitivity": (sensitivity_table, "lab_sensitivity.csv"),
    "heads": (heads_table, "head_comparison.md"),
    "asr": (asr_table, "asr/asr.csv"),
    "asr_differences": (asr_differences_table, "asr/asr_differences.csv"),
    "design": (design_table, "design/rlsfi_2d_measures.csv"),
    "locata_tasks": (locata_tasks_table, "localisation/locata_tasks.csv"),
    "locata_mismatch": (locata_mismatch_table, "localisation/locata_mismatch.csv"),
    "locata_findings": (locata_findings, "localisation/locata_tasks_realisations.csv"),
}


def render_page(text: str, reports: Path = ROOT / "reports") -> tuple[str, list[str]]:
    """The page with every marked table rewritten, and the names of those that changed."""
    changed, seen = [], set()

    def fill(match: re.Match) -> str:
        name = match["name"]
        if name not in TABLES:
            raise ValueError(f"docs/measurements.md: table marker {name!r} is not one of "
                             f"{sorted(TABLES)}; add it to tools/measurement_tables.py")
        seen.add(name)
        body = TABLES[name][0](reports)
        if body != match["body"]:
            changed.append(name)
        return match.group(1) + body + match.group(4)

    out = MARKER.sub(fill, text)
    missing = sorted(set(TABLES) - seen)
    if missing:
        raise ValueError(f"docs/measurements.md has no marker for table(s) {missing}")
    return out, changed


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    text = PAGE.read_text(encoding="utf-8")
    try:
        new, changed = render_page(text)
    except (ValueError, OSError) as e:
        print(e, file=sys.stderr)
        return 2
    if "--check" in args:
        for name in changed:
            print(f"docs/measurements.md: table {name!r} does not match "
                  f"reports/{TABLES[name][1]}; run PYTHONPATH=. python tools/measurement_tables.py",
                  file=sys.stderr)
        return 1 if changed else 0
    PAGE.write_text(new, encoding="utf-8")
    print(f"{len(changed)} table(s) rewritten: {', '.join(changed) or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
