"""What the study's numbers say about its lab: a sensitivity study on the Dask batch.
``python -m sim.batch.sensitivity``.

The batch of ``scenarios/lab_sensitivity.yaml`` (trials shaped like the study's scenes)
is run once per combination of

* room volume at the study's T60 0.4 s (:data:`ROOMS`: shoeboxes from 90 to 1050 m^3,
  the head 1.2 m high at the same fractions of the floor as in ``two_speaker.yaml``),
* T60 (:data:`T60S`) in the default 6 x 5 x 3 m room,
* source directivity (:data:`PATTERNS`: every source faces the head),

on one Dask cluster. Every run has the same trials (same seed: the same scenes and
speech), so the differences between combinations are paired. The trials are a random
subset of the study's 84 scenes, whose mean differs from the full grid's; each
combination's levels are therefore reported *calibrated*: the full study's omni
levels in the default room (``reports/results.csv``, the committed run; where its
``speech_manifest.csv`` shows voices drawn per repetition, only the repetitions that
speak the batch's talkers) plus the combination's paired difference to the omni /
default-room run of the batch.

A combination reproduces the study when its calibrated input and 2-D output both lie
within :data:`MATCH_DB` of the study's (mean over both interferer heights). Writes
``reports/lab_sensitivity.md``, ``reports/lab_sensitivity.csv`` and
``reports/lab_sensitivity.png`` (the 2-D output and the 2-D gain against the volume,
one curve per directivity).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from beamforming.colours import method_colour
from sim.batch.runner import run_batch
from sim.batch.summary import load_results
from sim.checks import writable_dir
from sim.cli import Interrupted, Parser, run_cli
from sim.evaluate.tables import PAPER
from sim.extras import require
from sim.scenario import load_scenario, parse_scenario

__all__ = ["ROOMS", "T60S", "PATTERNS", "MATCH_DB", "BATCH_COLUMNS", "combinations", "run",
           "batch_means", "report", "main"]

#: Rooms of the volume sweep (Lx, Ly, Lz) / m, at T60 0.4 s.
ROOMS = ((6.0, 5.0, 3.0), (7.5, 6.0, 3.0), (9.0, 7.0, 3.2), (11.0, 8.5, 3.5),
         (14.0, 10.0, 4.0), (18.0, 13.0, 4.5))
#: Reverberation times of the T60 sweep in the default room, s.
T60S = (0.3, 0.4, 0.5)
#: Source patterns (all facing the head).
PATTERNS = ("omni", "cardioid", "loudspeaker")
#: Largest difference to the study's input and 2-D output that counts as reproduced, dB.
MATCH_DB = 0.5
DEFAULT_ROOM = ROOMS[0]
HEAD_XY_FRAC = (2.8 / 6.0, 2.2 / 5.0)     # two_speaker.yaml's head over the floor
HEAD_HEIGHT_M = 1.2


def combinations() -> list[dict]:
    """Every (room, T60, pattern) of the study, the default room's only once."""
    out = []
    for p in PATTERNS:
        for dims in ROOMS:
            out.append({"dims": dims, "t60": 0.4, "pattern": p})
        for t in T60S:
            if t != 0.4:
                out.append({"dims": DEFAULT_ROOM, "t60": t, "pattern": p})
    return out


def _label(c) -> str:
    x, y, z = c["dims"]
    return f"{c['pattern']}_{x:g}x{y:g}x{z:g}_t{c['t60']:g}"


def _scenario(base, c):
    d = base.model_dump(mode="python")
    mc = d["montecarlo"]
    x, y, z = c["dims"]
    d["room"].update(dimensions_m=[x, y, z], t60_s=c["t60"], absorption=None)
    d["head"]["position_m"] = [HEAD_XY_FRAC[0] * x, HEAD_XY_FRAC[1] * y, HEAD_HEIGHT_M]
    mc["room"] = {"dimensions_m": [x, y, z], "t60_s": c["t60"],
                  "head_position_frac": [HEAD_XY_FRAC[0], HEAD_XY_FRAC[1], HEAD_HEIGHT_M / z]}
    mc["directivity"] = {"patterns": [c["pattern"]], "facing_error_deg": 0.0}
    return parse_scenario(d, base_dir=Path(base.path).parent if base.path else None,
                          source=f"{base.name}[{_label(c)}]")


def run(base_path, out_dir, *, workers: int = 2, trials: int | None = None,
        cache_dir=None, progress: bool = True) -> pd.DataFrame:
    """Run every combination (resuming stored trials) on one local Dask cluster; one row
    per combination with the mean fwSegSNR of the input and the designs."""
    distributed = require("distributed", "the sensitivity batch (a local Dask cluster)",
                          "dask")
    Client, LocalCluster = distributed.Client, distributed.LocalCluster

    base = load_scenario(base_path)
    combos = combinations()
    scenarios = [(c, _scenario(base, c)) for c in combos]      # all validated first
    rows = []
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        for c, sc in scenarios:
            out = Path(out_dir) / _label(c)
            res = run_batch(sc, out, trials=trials, client=client, resume=out.exists(),
                            progress=progress, cache_dir=cache_dir, write_report=False)
            if res.failed:
                raise RuntimeError(f"{_label(c)}: {len(res.failed)} trials failed")
            df = load_results(out)
            x, y, z = c["dims"]
            rows.append({"pattern": c["pattern"], "room": f"{x:g} x {y:g} x {z:g}",
                         "volume_m3": x * y * z, "t60_s": c["t60"], "trials": len(df),
                         **{k: float(df[k].mean()) for k in
                            ("input_db", "rlsfi_1d_db", "rlsfi_2d_db")}})
    return pd.DataFrame(rows)


def _study() -> dict:
    return {k: float(np.mean(PAPER[90.0][k] + PAPER[73.3][k]))
            for k in ("input", "rlsfi_1d", "rlsfi_2d")}


def _full_omni(results_csv, talkers: dict | None = None) -> tuple[dict, str]:
    """The full study's mean levels, and which of its repetitions they cover: with
    ``talkers`` (``{"target": spec, "interferer": spec}``, the batch's voices) and a
    ``speech_manifest.csv`` beside ``results_csv``, only the repetitions whose pair is
    the batch's (a study that draws its voices per repetition speaks other talkers in
    the others, whose levels the batch's paired differences do not cover)."""
    r = pd.read_csv(results_csv)
    covered = "all its repetitions"
    manifest = Path(results_csv).with_name("speech_manifest.csv")
    if talkers and manifest.is_file() and "repetition" in r.columns:
        pairs = pd.read_csv(manifest).groupby(["repetition", "role"]).voice.first().unstack()
        keep = [int(k) for k, v in pairs.iterrows()
                if all(v.get(role) == spec for role, spec in talkers.items())]
        if not keep:
            raise ValueError(f"--full {results_csv}: no repetition has the batch's talkers "
                             f"({', '.join(f'{k} {v}' for k, v in talkers.items())}; "
                             f"{manifest.name}); pass a study run with them")
        r = r[r.repetition.isin(keep)]
        covered = (f"its repetition{'s' if len(keep) > 1 else ''} "
                   f"{', '.join(map(str, keep))} of {len(pairs)}, the one"
                   f"{'s' if len(keep) > 1 else ''} with the batch's talkers ("
                   + ", ".join(f"{k} {v}" for k, v in talkers.items()) + ")")
    return {k: float(r[f"{k}_db"].mean()) for k in ("input", "rlsfi_1d", "rlsfi_2d")}, covered


def report(table: pd.DataFrame, full_results_csv, out_dir,
           talkers: dict | None = None) -> list[Path]:
    """Calibrate, judge and plot (see the module docstring); returns the files.
    ``talkers``: the batch's voices (``{"target": spec, "interferer": spec}``), to
    calibrate to the full study's repetitions that speak them (:func:`_full_omni`)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = table.copy()
    ref = t[(t.pattern == "omni") & (t.volume_m3 == np.prod(DEFAULT_ROOM)) & (t.t60_s == 0.4)]
    if len(ref) != 1:
        raise ValueError("the omni run in the default room at T60 0.4 s is missing")
    (full, covered), study = _full_omni(full_results_csv, talkers), _study()
    for k in ("input", "rlsfi_1d", "rlsfi_2d"):
        t[f"{k}_cal_db"] = full[k] + t[f"{k}_db"] - float(ref[f"{k}_db"].iloc[0])
    t["gain_2d_db"] = t["rlsfi_2d_cal_db"] - t["input_cal_db"]
    t["d_input_db"] = t["input_cal_db"] - study["input"]
    t["d_2d_db"] = t["rlsfi_2d_cal_db"] - study["rlsfi_2d"]
    t["reproduces"] = (t.d_input_db.abs() <= MATCH_DB) & (t.d_2d_db.abs() <= MATCH_DB)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "lab_sensitivity.csv", out / "lab_sensitivity.md", out / "lab_sensitivity.png"]
    t.to_csv(files[0], index=False, float_format="%.4f")

    # Every curve is the 2-D design, so all take its colour (one colour per method in
    # every figure); the source patterns differ by marker and line style.
    styles = {"omni": "o-", "cardioid": "s--", "loudspeaker": "^:"}
    colour = method_colour("rlsfi_2d")
    vol = t[t.t60_s == 0.4].sort_values("volume_m3")
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for p in PATTERNS:
        part = vol[vol.pattern == p]
        ax[0].plot(part.volume_m3, part.rlsfi_2d_cal_db, styles[p], color=colour, label=p)
        ax[1].plot(part.volume_m3, part.gain_2d_db, styles[p], color=colour, label=p)
    ax[0].axhline(study["rlsfi_2d"], color="k", ls="--", label="study")
    ax[1].axhline(study["rlsfi_2d"] - study["input"], color="k", ls="--", label="study")
    for a, yl in zip(ax, ("2-D output fwSegSNR / dB", "2-D gain over the input / dB")):
        a.set_xscale("log")
        a.set_xlabel("room volume / m^3 (T60 0.4 s)")
        a.set_ylabel(yl)
        a.grid(True, alpha=0.3)
        a.legend(title="sources")
    fig.tight_layout()
    fig.savefig(files[2], dpi=120)
    plt.close(fig)

    ok = t[t.reproduces]
    lines = ["# What the study's numbers say about its lab", "",
             f"`python -m sim.batch.sensitivity`: the batch of `scenarios/lab_sensitivity.yaml` "
             f"({int(t.trials.iloc[0])} trials shaped like the study's scenes, "
             "the same in every run) per room, T60 and source pattern (facing the head). "
             "Levels are calibrated to the full study: the committed omni run "
             f"(input {full['input']:.2f} dB, 2-D {full['rlsfi_2d']:.2f} dB, mean over "
             f"both interferer heights and {covered}) plus each run's paired "
             "difference to the batch's "
             "omni / 6 x 5 x 3 m / 0.4 s run. The study: input "
             f"{study['input']:.2f} dB, 2-D {study['rlsfi_2d']:.2f} dB, 2-D gain "
             f"{study['rlsfi_2d'] - study['input']:+.2f} dB. Reproduced: input and 2-D "
             f"output both within {MATCH_DB:g} dB of the study's.", "",
             "| sources | room / m | volume / m^3 | T60 / s | input | 2-D | 2-D gain | "
             "input - study | 2-D - study | reproduces |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | :---: |"]
    for _, r in t.sort_values(["pattern", "t60_s", "volume_m3"]).iterrows():
        lines.append(f"| {r.pattern} | {r.room} | {r.volume_m3:.0f} | {r.t60_s:g} | "
                     f"{r.input_cal_db:.2f} | {r.rlsfi_2d_cal_db:.2f} | {r.gain_2d_db:+.2f} | "
                     f"{r.d_input_db:+.2f} | {r.d_2d_db:+.2f} | "
                     f"{'yes' if r.reproduces else 'no'} |")
    lines += ["", "![2-D output and gain against the room volume](lab_sensitivity.png)", ""]
    if len(ok):
        lines.append("Reproducing combinations: " + "; ".join(
            f"{r.pattern} in {r.room} m ({r.volume_m3:.0f} m^3, T60 {r.t60_s:g} s)"
            for _, r in ok.iterrows()) + ".")
    else:
        best = t.assign(err=t.d_input_db.abs() + t.d_2d_db.abs()).sort_values("err").iloc[0]
        lines.append(f"No combination reproduces both; the closest is {best.pattern} in "
                     f"{best.room} m ({best.volume_m3:.0f} m^3, T60 {best.t60_s:g} s): input "
                     f"{best.d_input_db:+.2f} dB, 2-D {best.d_2d_db:+.2f} dB from the study.")
    lines.append("")
    files[1].write_text("\n".join(lines))
    return files


def _parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m sim.batch.sensitivity", description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default="scenarios/lab_sensitivity.yaml",
                   help="the batch scenario (default: %(default)s)")
    p.add_argument("--out", default="out/lab_sensitivity",
                   help="batch stores, resumable (default: %(default)s)")
    p.add_argument("--report", default="reports",
                   help="where the report files go (default: %(default)s)")
    p.add_argument("--full", default="reports/results.csv",
                   help="the full omni study's results, for calibration (default: %(default)s)")
    p.add_argument("--workers", type=int, default=2,
                   help="local Dask worker processes (default: %(default)s)")
    p.add_argument("--trials", type=int, default=None,
                   help="trials per combination (default: the scenario's)")
    p.add_argument("--cache", default=None,
                   help="cache directory (default: $HEADROOM_CACHE or ./.cache/headroom)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bars (default: shown)")
    p.add_argument("--recalibrate", default=None, metavar="CSV",
                   help="run no batch: take the batch means of CSV (a lab_sensitivity.csv "
                   "this command wrote) and calibrate them again to --full, after the "
                   "full study changed (default: off, run the batches)")
    return p


#: Columns of the batch means :func:`run` returns (what ``--recalibrate`` reads back).
BATCH_COLUMNS = ("pattern", "room", "volume_m3", "t60_s", "trials", "input_db",
                 "rlsfi_1d_db", "rlsfi_2d_db")


def batch_means(csv) -> pd.DataFrame:
    """The batch means (:data:`BATCH_COLUMNS`) of a ``lab_sensitivity.csv`` :func:`report`
    wrote, as :func:`run` returned them."""
    t = pd.read_csv(csv)
    missing = [c for c in BATCH_COLUMNS if c not in t.columns]
    if missing:
        raise ValueError(f"--recalibrate {csv}: no column(s) {', '.join(missing)}; pass a "
                         "lab_sensitivity.csv written by python -m sim.batch.sensitivity")
    return t[list(BATCH_COLUMNS)]


def _talkers(scenario_path) -> dict:
    """The batch scenario's voices by role (its ``speech`` section)."""
    sp = load_scenario(scenario_path).speech
    return {"target": sp.target, "interferer": sp.interferer}


def _main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if not Path(args.full).is_file():
        raise ValueError(f"--full {args.full}: not found (run: python -m sim.run "
                         "scenarios/two_speaker.yaml)")
    if args.workers < 1 or (args.trials is not None and args.trials < 1):
        raise ValueError("--workers and --trials must be >= 1")
    writable_dir(args.report, "--report")                  # before the batches
    if args.recalibrate is not None:
        if not Path(args.recalibrate).is_file():
            raise ValueError(f"--recalibrate {args.recalibrate}: not found")
        files = report(batch_means(args.recalibrate), args.full, args.report,
                       _talkers(args.scenario))
        print(Path(files[1]).read_text())
        return 0
    writable_dir(args.out, "--out")
    try:
        table = run(args.scenario, args.out, workers=args.workers, trials=args.trials,
                    cache_dir=args.cache, progress=not args.no_progress)
    except KeyboardInterrupt:
        raise Interrupted(f"finished trials are kept in {args.out}; the same command "
                          "resumes them") from None
    files = report(table, args.full, args.report, _talkers(args.scenario))
    print(Path(files[1]).read_text())
    return 0


def main(argv=None) -> int:
    """Exit status 0, 2 (bad input), 130 (Ctrl-C) or 1 (a bug)."""
    return run_cli(_main, argv, prog="sim.batch.sensitivity")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
