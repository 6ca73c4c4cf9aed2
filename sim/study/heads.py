"""The study's array on heads of several shapes, beside the study: ``python -m sim.study.heads``.

Runs the two-speaker study with the heads of :data:`HEAD_SCENARIOS` (``--heads`` picks
some): the study's EARS array on its fitted rigid sphere (``scenarios/two_speaker.yaml``,
the default), the old invented layout on an 87.5 mm sphere
(``scenarios/two_speaker_nao_like.yaml``), and the EARS microphones on two BEM heads
(``scenarios/two_speaker_mesh_nao_like.yaml``, ``..._mesh_head_torso.yaml``:
:class:`sim.head.mesh.MeshHead`, tabulated). It writes ``head_comparison.md`` and
``head_comparison.csv``: per head the DI figures of both RLSFI designs (the 1-D DI near
400 Hz, where the study has its 1-D maximum, among them) and their WNG (mean, and the
share of the band at the WNG bound), the 1-D and 2-D gains (output
minus input fwSegSNR, mean over the target azimuths) with the interferer at head height
and raised, the share of the gap between the sphere's 2-D gain and the study's that
each head closes, and whether each of the study's claims reproduces; the study's values
beside them (:data:`sim.evaluate.tables.PAPER`). Every number and verdict is computed
from the runs.

Every fwSegSNR figure carries its 95 % interval: the t interval over the study's
repetitions (each repetition's mean over its scenes is one independent value, as in
the study's tables, :func:`sim.evaluate.tables.pooled_interval`), printed as
``estimate ± half-width`` and in the CSV's ``<head>_ci95_low`` / ``<head>_ci95_high``.
The DI and WNG figures come from the designs alone (no seed enters them) and have none.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from sim.cache import Cache, parse_size
from sim.checks import writable_dir
from sim.cli import Parser, run_cli
from sim.evaluate.tables import (
    KEYS,
    PAPER,
    PAPER_DI,
    design_table,
    pooled_interval,
    repetition_means,
)
from sim.scenario import load_scenario
from sim.scene import build_head
from sim.stats import Interval, mean_interval
from sim.study.claims import claims
from sim.study.engine import run_study

__all__ = ["HEAD_SCENARIOS", "STUDY_GAIN_TOLERANCE_DB", "gains", "gain_intervals",
           "head_figures", "paper_figures", "comparison_table", "comparison_markdown",
           "compare_heads"]

ROOT = Path(__file__).resolve().parents[2]
#: The compared heads: name -> scenario (identical but for the head section).
HEAD_SCENARIOS = {"ears": ROOT / "scenarios" / "two_speaker.yaml",
                  "old_layout": ROOT / "scenarios" / "two_speaker_nao_like.yaml",
                  "mesh_nao_like": ROOT / "scenarios" / "two_speaker_mesh_nao_like.yaml",
                  "mesh_head_torso": ROOT / "scenarios" / "two_speaker_mesh_head_torso.yaml"}
#: The head whose 2-D gain the "gap closed" figure starts from.
REFERENCE_HEAD = "ears"
#: The frequency of the study's 1-D DI maximum (about 8 dB), Hz.
DI_1D_PEAK_HZ = 400.0
#: A mean gain (or its change) "reproduces the study's level" within this margin, dB.
STUDY_GAIN_TOLERANCE_DB = 0.5
#: A design's WNG within this of its lower bound counts as at the bound, dB (the RLSFI
#: solver meets an active bound to machine precision, tests/test_rlsfi.py; the margin
#: only keeps printed, rounded curves from falling off it).
WNG_AT_BOUND_DB = 0.01
#: The interferer elevations of the study (theta, deg): at head height and raised.
THETA_IN, THETA_OUT = 90.0, 73.3


def gains(summary: pd.DataFrame) -> dict:
    """Mean gains (output minus input fwSegSNR over the target azimuths), dB.

    ``summary``: rows per (theta_int_deg, target_azimuth_deg) with ``input_db``,
    ``rlsfi_1d_db``, ``rlsfi_2d_db``. Keys ``g1d_90, g1d_73, g2d_90, g2d_73`` and the
    changes ``d1d, d2d`` (raised minus head height)."""
    out = {}
    for key, theta in (("90", THETA_IN), ("73", THETA_OUT)):
        part = summary[np.isclose(summary.theta_int_deg, theta)]
        for dim in ("1d", "2d"):
            out[f"g{dim}_{key}"] = float((part[f"rlsfi_{dim}_db"] - part.input_db).mean())
    out["d1d"] = out["g1d_73"] - out["g1d_90"]
    out["d2d"] = out["g2d_73"] - out["g2d_90"]
    return out


def gain_intervals(scenes: pd.DataFrame) -> dict[str, Interval]:
    """The 95 % intervals of :func:`gains` over the repetitions of the per-scene table.

    Keys as :func:`gains` and ``margin_2d_1d_min_db``: the smallest 2-D minus 1-D
    difference of the (theta_int, target azimuth) rows, with the interval of that row.
    The changes ``d1d, d2d`` are paired: the interval of the per-repetition changes."""
    out, per = {}, {}
    for key, theta in (("90", THETA_IN), ("73", THETA_OUT)):
        part = scenes[np.isclose(scenes.theta_int_deg, theta)]
        for dim in ("1d", "2d"):
            gain = part[f"rlsfi_{dim}_db"] - part.input_db
            out[f"g{dim}_{key}"] = pooled_interval(part, gain)
            per[f"g{dim}_{key}"] = repetition_means(part, gain)
    for dim in ("1d", "2d"):
        out[f"d{dim}"] = mean_interval(per[f"g{dim}_73"] - per[f"g{dim}_90"])
    rows = [mean_interval(repetition_means(p, p.rlsfi_2d_db - p.rlsfi_1d_db))
            for _, p in scenes.groupby(KEYS, sort=False)]
    out["margin_2d_1d_min_db"] = min(rows, key=lambda i: i.estimate)
    return out


def paper_figures() -> dict:
    """The study's gains from its fwSegSNR bars (:data:`PAPER`), as :func:`gains`."""
    rows = [{"theta_int_deg": t, "input_db": i, "rlsfi_1d_db": a, "rlsfi_2d_db": b}
            for t, v in PAPER.items()
            for i, a, b in zip(v["input"], v["rlsfi_1d"], v["rlsfi_2d"])]
    return gains(pd.DataFrame(rows))


def head_figures(result) -> dict:
    """The compared figures of one study run (:class:`sim.study.engine.StudyResult`):
    :func:`gains`, the DI and WNG figures over 300..5000 Hz (look straight ahead), the smallest
    2-D over 1-D margin, ``intervals`` (:func:`gain_intervals`) and the verdict of each
    of the study's claims (:func:`sim.study.claims.claims` with the intervals over the
    repetitions, keyed ``claim_<i>``)."""
    s = result.summary()
    design = design_table(result)
    d1, d2 = design.di_1d_db.to_numpy(), design.di_2d_db.to_numpy()
    f = design.freq_hz.to_numpy()
    mid = (f >= 400) & (f <= 3400)
    out = dict(gains(s), di2d_above11_pct=100 * float(np.mean(d2 > 11)),
               di2d_min_db=float(d2.min()), di2d_max_db=float(d2.max()),
               di1d_below0_pct=100 * float(np.mean(d1[mid] < 0)),
               di1d_min_db=float(d1.min()), di1d_min_hz=float(f[np.argmin(d1)]),
               di1d_at400_db=float(d1[np.argmin(np.abs(f - DI_1D_PEAK_HZ))]),
               margin_2d_1d_min_db=float((s.rlsfi_2d_db - s.rlsfi_1d_db).min()))
    for m in ("1d", "2d"):                    # the WNG the robustness bound leaves
        w = design[f"wng_{m}_db"].to_numpy()
        bound = float(result.plan.method_params[f"rlsfi_{m}"]["wng_db"])
        out[f"wng{m}_mean_db"] = float(w.mean())
        out[f"wng{m}_bound_pct"] = 100 * float(np.mean(w <= bound + WNG_AT_BOUND_DB))
    out["intervals"] = gain_intervals(result.scenes)
    for i, c in enumerate(claims(s, design, scenes=result.scenes)):
        out[f"claim_{i}"] = (c["claim"], c["reproduced"])
    return out


def _verdict(ok) -> str:
    return {True: "yes", False: "**no**", None: "n/a"}[ok]


def _close(x: float, ref: float) -> bool:
    return bool(abs(x - ref) <= STUDY_GAIN_TOLERANCE_DB)


def _interval(fig: dict, key: str) -> Interval | None:
    """The interval of a figure (None: a DI figure, or a run without intervals)."""
    return fig.get("intervals", {}).get(key)


def _bounds(fig: dict, key: str) -> tuple[float, float]:
    iv = _interval(fig, key)
    return (np.nan, np.nan) if iv is None else (iv.low, iv.high)


def comparison_table(figs: dict[str, dict]) -> pd.DataFrame:
    """One row per quantity: the value for each head, its 95 % interval
    (``<head>_ci95_low``, ``<head>_ci95_high``; NaN for the DI and WNG figures, which no seed
    moves) and the study's (NaN where the study gives no number). ``figs``: head name
    -> :func:`head_figures`."""
    p = paper_figures()
    rows = [("2-D DI > 11 dB, % of 300..5000 Hz", "di2d_above11_pct", np.nan),
            ("2-D DI minimum, dB", "di2d_min_db", np.nan),
            ("2-D DI maximum, dB", "di2d_max_db", 12.3),
            ("1-D DI < 0 dB, % of 400..3400 Hz", "di1d_below0_pct", np.nan),
            ("1-D DI minimum, dB", "di1d_min_db", -13.0),
            ("1-D DI minimum at, Hz", "di1d_min_hz", 2300.0),
            ("1-D DI at 400 Hz, dB", "di1d_at400_db", 8.0),
            ("1-D WNG mean over 300..5000 Hz, dB", "wng1d_mean_db", np.nan),
            ("1-D WNG at its bound, % of 300..5000 Hz", "wng1d_bound_pct", np.nan),
            ("2-D WNG mean over 300..5000 Hz, dB", "wng2d_mean_db", np.nan),
            ("2-D WNG at its bound, % of 300..5000 Hz", "wng2d_bound_pct", np.nan),
            ("1-D gain, theta_int 90, dB", "g1d_90", p["g1d_90"]),
            ("1-D gain, theta_int 73.3, dB", "g1d_73", p["g1d_73"]),
            ("1-D gain change (shrink), dB", "d1d", p["d1d"]),
            ("2-D gain, theta_int 90, dB", "g2d_90", p["g2d_90"]),
            ("2-D gain, theta_int 73.3, dB", "g2d_73", p["g2d_73"]),
            ("2-D gain change, dB", "d2d", p["d2d"]),
            ("smallest 2-D minus 1-D margin, dB", "margin_2d_1d_min_db", np.nan)]
    if REFERENCE_HEAD in figs:
        ref0 = figs[REFERENCE_HEAD]["g2d_90"]
        for f in figs.values():
            f["gap_closed_pct"] = 100 * (f["g2d_90"] - ref0) / (p["g2d_90"] - ref0)
        rows.append((f"share of the {REFERENCE_HEAD} sphere's 2-D gap to the study closed "
                     "(theta_int 90), %", "gap_closed_pct", 100.0))
    return pd.DataFrame([{"quantity": q, "key": k, **{h: f[k] for h, f in figs.items()},
                          **{f"{h}_ci95_{s}": b for h, f in figs.items()
                             for s, b in zip(("low", "high"), _bounds(f, k))},
                          "study": ref} for q, k, ref in rows])


def _number(v: float, sign: bool = False) -> str:
    """A figure without an interval: whole numbers from 100 on, else two decimals."""
    if not np.isfinite(v):
        return ""
    return f"{v:.0f}" if abs(v) >= 100 else f"{v:+.2f}" if sign else f"{v:.2f}"


def _cell(fig: dict, key: str, sign: bool = False) -> str:
    """A figure for the Markdown: ``estimate ± half-width`` where it has an interval."""
    iv = _interval(fig, key)
    return _number(fig[key], sign) if iv is None else iv.text(2, sign=sign)


def _claim_rows(figs: dict[str, dict]) -> list[str]:
    """Markdown rows: each study claim (the run's verdicts), then the level checks."""
    p = paper_figures()
    names = list(figs)
    first = figs[names[0]]
    lines = []
    for key in sorted(k for k in first if k.startswith("claim_")):
        text = first[key][0]
        lines.append(f"| {text} | " + " | ".join(_verdict(figs[h][key][1]) for h in names)
                     + " |")
    tol = f"{STUDY_GAIN_TOLERANCE_DB:g} dB"
    for label, k in (("1-D gain shrink", "d1d"), ("2-D gain level at theta_int 90", "g2d_90"),
                     ("2-D gain level at theta_int 73.3", "g2d_73")):
        lines.append(f"| {label} within {tol} of the study's {p[k]:+.2f} dB | " + " | ".join(
            f"{_verdict(_close(figs[h][k], p[k]))} ({_cell(figs[h], k, sign=True)} dB)"
            for h in names) + " |")
    return lines


def comparison_markdown(figs: dict[str, dict], quick: bool) -> str:
    """``head_comparison.md``: the table of :func:`comparison_table` and the claims."""
    names = list(figs)
    tab = comparison_table(figs)
    reps = {iv.n for f in figs.values() for iv in f.get("intervals", {}).values()}
    lines = ["# The study's array on heads of several shapes, beside the study", "",
             f"{len(names)} runs of the two-speaker study ({'quick, ' if quick else ''}"
             f"`python -m sim.study.heads{' --quick' if quick else ''}`), identical but for "
             "the head:", ""]
    lines += [f"* `{h}` (`{HEAD_SCENARIOS[h].relative_to(ROOT)}`): {figs[h]['head']}"
              for h in names]
    lines += ["", "Gains are output minus input fwSegSNR, mean over the 7 target azimuths; "
              "the study's from its bar figure. DI and WNG of the designs looking straight "
              "ahead, over 300..5000 Hz. "
              f"The study's DI statements: 2-D {PAPER_DI['2d']}; 1-D {PAPER_DI['1d']}.", "",
              "Every fwSegSNR figure is the mean ± the half-width of its 95 % t interval over "
              f"the {' / '.join(map(str, sorted(reps))) or '1'} repetitions of each run (each "
              "repetition's mean over its scenes one independent value; the changes paired "
              "per repetition; the smallest margin: the interval of that row). The DI "
              "and WNG figures come from the designs alone, which no seed enters: they have no "
              "interval; nor does the share of the gap closed, a ratio of two runs' means "
              "(its numerator's interval is the 2-D gain's). The study gives no intervals.",
              "",
              "| quantity | " + " | ".join(f"`{h}`" for h in names) + " | the study |",
              "| --- | " + " | ".join("---:" for _ in names) + " | ---: |"]
    for _, r in tab.iterrows():
        lines.append(f"| {r.quantity} | " + " | ".join(_cell(figs[h], r.key) for h in names)
                     + f" | {_number(r.study)} |")
    lines += ["", "## Which claims reproduce", "",
              "| claim | " + " | ".join(f"`{h}`" for h in names) + " |",
              "| --- | " + " | ".join(":---:" for _ in names) + " |"]
    lines += _claim_rows(figs)
    return "\n".join(lines) + "\n"


def compare_heads(out_dir, quick: bool = False, cache=None, workers: int | None = None,
                  scenarios: dict | None = None) -> dict[str, dict]:
    """Run the study for each head of ``scenarios`` (default :data:`HEAD_SCENARIOS`) and
    write ``head_comparison.md`` and ``head_comparison.csv`` into ``out_dir``.

    Returns head name -> :func:`head_figures`."""
    out_dir = Path(out_dir)
    figs = {}
    for name, path in (scenarios or HEAD_SCENARIOS).items():
        scenario = load_scenario(path)
        res = run_study(scenario, quick=quick, progress=False, cache=cache, workers=workers)
        figs[name] = dict(head_figures(res), head=build_head(scenario).describe())
    comparison_table(figs).to_csv(out_dir / "head_comparison.csv", index=False,
                                  float_format="%.4f")
    (out_dir / "head_comparison.md").write_text(comparison_markdown(figs, quick))
    return figs


def _parser():
    p = Parser(prog="python -m sim.study.heads", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="reports", help="directory of head_comparison.md/.csv "
                   "(default: reports)")
    p.add_argument("--quick", action="store_true", help="short speech (speech."
                   "quick_duration_s per source; default: off, the full study)")
    p.add_argument("--cache", default=None, help="cache directory for designs and RIRs "
                   "(default: $HEADROOM_CACHE or ./.cache/headroom)")
    p.add_argument("--cache-size", default=None, metavar="SIZE",
                   help="cache bound, e.g. 2G (default: $HEADROOM_CACHE_SIZE or 2G)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes "
                   "(default: min(2, CPUs))")
    p.add_argument("--heads", nargs="+", default=None, metavar="HEAD",
                   help=f"the heads to run (default all: {', '.join(HEAD_SCENARIOS)})")
    return p


def _main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be a whole number >= 1 (got {args.workers})")
    size = None if args.cache_size is None else parse_size(args.cache_size, "--cache-size")
    out = Path(args.out)
    writable_dir(out, "--out")
    cache = Cache(args.cache, max_bytes=size)
    t0 = time.perf_counter()
    heads = args.heads or list(HEAD_SCENARIOS)
    unknown = [h for h in heads if h not in HEAD_SCENARIOS]
    if unknown:
        raise ValueError(f"--heads: unknown {', '.join(unknown)} (known: "
                         f"{', '.join(HEAD_SCENARIOS)})")
    compare_heads(out, quick=args.quick, cache=cache, workers=args.workers,
                  scenarios={h: HEAD_SCENARIOS[h] for h in heads})
    print(f"wrote {out / 'head_comparison.md'} and {out / 'head_comparison.csv'} "
          f"({time.perf_counter() - t0:.0f} s)")
    return 0


def main(argv=None) -> int:
    return run_cli(_main, argv, prog="sim.study.heads")


if __name__ == "__main__":
    raise SystemExit(main())
