"""Run the two-speaker study of a scenario and write its report.

Usage::

    python -m sim.run SCENARIO [--out DIR] [--quick] [--no-progress] [--cache DIR]
                               [--workers N] [--scheduler tcp://HOST:PORT]
                               [--repetitions R]

* ``SCENARIO``: a YAML scenario with a ``study`` section (e.g.
  ``scenarios/two_speaker.yaml``). A bad scenario is reported as one clear message
  (every problem on its own line) and exits with status 2 before any work is done.
* ``--out``: report directory; default ``reports/`` for the default scenario
  (``scenarios/two_speaker.yaml``) and ``out/<scenario name>/`` otherwise
  (``out/<name>-quick/`` with ``--quick``). It and the cache are checked to be
  writable before any work.
* ``--quick``: speech of ``speech.quick_duration_s`` seconds per source.
* ``--cache``: cache directory for designs and RIRs (default ``$HEADROOM_CACHE`` or
  ``./.cache/headroom``; ``off`` disables it); ``--cache-size`` its bound (default
  ``$HEADROOM_CACHE_SIZE`` or 2G, least recently used entries deleted beyond it).
* ``--workers``: local worker processes of the evaluation; ``--scheduler``: run it on
  a Dask cluster instead (:class:`sim.evaluate.executor.Executor`).
* ``--list``: print every registry a scenario names from (beamformer methods with their
  parameters, metrics, localisers, room engines) and exit; with ``SCENARIO``, its
  plugins' entries too and the effective parameters of its methods
  (:func:`sim.scenario.registries.registries_text`).
* ``--repetitions``: run R repetitions of the grid instead of the scenario's
  ``study.repetitions`` / ``study.quick_repetitions``
  (1..:data:`sim.scenario.study.MAX_REPETITIONS`), e.g. a long study with the metric
  ``asr`` whose three repetitions would not fit the time at hand.

At the end a one-screen summary: the two fwSegSNR tables, the study's claims tested on
the data, the files written and the wall time. A scenario with a ``motion`` section
runs the moving-head study instead (:mod:`sim.study.motion`: ``fwsegsnr.csv`` with a
``steering`` column, framewise fwSegSNR over time with the head angle,
``summary.md``); its summary prints the tables of ``summary.md``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from sim.cache import Cache, parse_size
from sim.checks import output_dir, writable_dir
from sim.cli import Interrupted, Parser, run_cli
from sim.evaluate.asr import asr_table
from sim.evaluate.plan import with_repetitions
from sim.evaluate.tables import design_table
from sim.scenario import ScenarioError, load_scenario
from sim.scenario.registries import registries_text
from sim.scenario.study import MAX_REPETITIONS
from sim.study.claims import claims
from sim.study.engine import run_study
from sim.study.markdown import pm
from sim.study.motion import run_motion_study
from sim.study.motion_report import summary_markdown

DEFAULT_SCENARIO = Path("scenarios") / "two_speaker.yaml"


def _parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m sim.run", description=__doc__.split("\n\n")[0])
    p.add_argument("scenario", nargs="?", default=None,
                   help="YAML scenario file with a 'study' section (optional with --list)")
    p.add_argument("--list", action="store_true",
                   help="print the registered methods (with the scenario's effective "
                   "parameters), metrics, localisers and room engines, and exit "
                   "(default: off)")
    p.add_argument("--out", default=None, type=output_dir, help="report directory (default: reports/ for the "
                   "default scenario, else out/<name>/)")
    p.add_argument("--quick", action="store_true", help="short speech: speech.quick_duration_s per source (default: off, speech.duration_s)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (default: a progress bar on stderr)")
    p.add_argument("--cache", default=None, help="cache directory for designs and RIRs, "
                   "'off' disables caching (default: $HEADROOM_CACHE or ./.cache/headroom)")
    p.add_argument("--cache-size", default=None, metavar="SIZE",
                   help="size bound of the cache, e.g. 500M or 2G; least recently used "
                   "entries are deleted beyond it (default: $HEADROOM_CACHE_SIZE or 2G)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes "
                   "(default 2; 1 runs in this process)")
    p.add_argument("--scheduler", default=None, help="address of a running Dask scheduler, "
                   "e.g. tcp://127.0.0.1:8786, for the evaluation (default: local processes)")
    p.add_argument("--repetitions", type=int, default=None, metavar="R",
                   help="repetitions of the grid, overriding study.repetitions (and "
                   "study.quick_repetitions) "
                   f"(1..{MAX_REPETITIONS}; default: the scenario's)")
    return p


def _with_repetitions(scenario, repetitions: int | None):
    """The scenario with ``--repetitions`` repetitions, quick or not
    (:func:`sim.evaluate.plan.with_repetitions`)."""
    if repetitions is None:
        return scenario
    if not 1 <= repetitions <= MAX_REPETITIONS:
        raise ValueError(f"--repetitions must be a whole number in 1..{MAX_REPETITIONS} "
                         f"(got {repetitions})")
    return with_repetitions(scenario, repetitions)


def default_out(scenario_path: Path, name: str, quick: bool) -> Path:
    """A run's default output folder: ``reports/`` for the default scenario's full run,
    else ``out/<name>/`` (``out/<name>-quick/`` with ``--quick``)."""
    try:
        is_default = scenario_path.resolve() == DEFAULT_SCENARIO.resolve()
    except OSError:
        is_default = False
    if is_default and not quick:
        return Path("reports")
    return Path("out") / (f"{name}-quick" if quick else name)


def summary_text(result, wall_s: float) -> str:
    """The one-screen summary printed at the end of a run."""
    s = result.summary()
    chans = ["input"] + list(result.plan.methods)
    lines = [f"== {result.plan.name}: {result.info['n_scenes']} scenes, "
             f"{result.info['duration_s']:.1f} s of speech per source"
             f"{' (quick)' if result.info.get('quick') else ''} ==",
             "fwSegSNR / dB, mean over interferer azimuths "
             + (f"(+/- 95 % interval over {result.plan.repetitions} repetitions)"
                if result.plan.repetitions > 1 else "(one repetition: no interval)")]
    for theta, part in s.groupby("theta_int_deg", sort=False):
        hdr = f"  theta_int = {theta:g} deg   " + "".join(f"{c:>16s}" for c in chans)
        lines.append(hdr)
        for _, r in part.iterrows():
            cells = "".join(
                f"{pm(r[f'{c}_db'], r[f'{c}_ci95_low_db'], r[f'{c}_ci95_high_db']):>16s}"
                for c in chans)
            lines.append(f"    az {r.target_azimuth_deg:5.0f} deg        {cells}")
        means = "".join(f"{part[f'{c}_db'].mean():>16.2f}" for c in chans)
        lines.append(f"    mean                {means}")
    if "asr" in result.plan.metrics:
        lines += _asr_lines(result)
    design = design_table(result) if len(result.design_curves) else None
    lines.append("Claims of the study, tested on these data:")
    for c in claims(s, design, result.scenes):
        mark = {True: "REPRODUCED", False: "NOT reproduced", None: "n/a"}[c["reproduced"]]
        lines.append(f"  [{mark}] {c['claim']}\n      {c['evidence']}")
    if result.files:
        lines.append("Files written:")
        lines += [f"  {p}" for p in result.files]
    t = result.timings
    lines.append(f"Wall time {wall_s:.1f} s (designs {t.get('designs_s', 0):.1f} s, RIRs "
                 f"{t.get('rirs_s', 0):.1f} s, evaluation {t.get('evaluation_s', 0):.1f} s, "
                 f"report {t.get('report_s', 0):.1f} s; cache {result.info['cache']['hits']} hits"
                 f" / {result.info['cache']['misses']} misses)")
    return "\n".join(lines)


def _asr_lines(result) -> list[str]:
    """Keyword accuracy per signal, mean over the target azimuths (metric ``asr``)."""
    t = asr_table(result.asr_utterances, result.plan.methods, result.plan.seed)
    sigs = list(dict.fromkeys(t.signal))
    lines = ["Keyword accuracy / % (letter and digit), mean over target azimuths"]
    for theta, part in t.groupby("theta_int_deg", sort=False):
        m = part.groupby("signal", sort=False).keyword_accuracy.mean()
        lines.append(f"  theta_int = {theta:g} deg: " + ", ".join(
            f"{s} {100 * m[s]:.0f}" for s in sigs))
    return lines


def _main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.list:
        print(registries_text(None if args.scenario is None
                              else load_scenario(args.scenario)))
        return 0
    if args.scenario is None:
        raise ValueError("give a SCENARIO file (e.g. scenarios/two_speaker.yaml), or "
                         "--list to print what a scenario may name")
    t0 = time.perf_counter()
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be a whole number >= 1 (got {args.workers})")
    size = None if args.cache_size is None else parse_size(args.cache_size, "--cache-size")
    path = Path(args.scenario)
    scenario = load_scenario(path)
    if scenario.study is None:
        raise ScenarioError([("study", "missing: sim.run needs the study grid (a 'study' "
                              "section); use python -m sim.render for single scenes")],
                            str(path))
    scenario = _with_repetitions(scenario, args.repetitions)
    out = Path(args.out) if args.out else default_out(path, scenario.name, args.quick)
    if args.cache is not None and not args.cache.strip():
        raise ValueError("--cache is empty; pass a cache directory or 'off'")
    if args.cache is not None and args.cache.strip().lower() in {"off", "none", "0"}:
        cache = Cache(enabled=False)
    else:
        cache = Cache(args.cache, max_bytes=size)
    # Outputs first: a report or cache that cannot be written fails now, not after the run.
    writable_dir(out, "--out")
    if cache.enabled:
        writable_dir(cache.directory, "--cache")
    kept = f" in the cache {cache.directory}" if cache.enabled else ""
    try:
        if scenario.motion is not None:
            if args.scheduler is not None:
                raise ValueError("--scheduler: the moving-head study runs in this process; "
                                 "leave --scheduler out")
            result = run_motion_study(scenario, quick=args.quick, out_dir=out,
                                      progress=not args.no_progress, cache=cache)
            print(summary_markdown(result))
            print("Files written:\n" + "\n".join(f"  {p}" for p in result.files))
            print(f"Wall time {time.perf_counter() - t0:.1f} s")
            return 0
        result = run_study(scenario, quick=args.quick, out_dir=out,
                           progress=not args.no_progress, cache=cache, workers=args.workers,
                           scheduler=args.scheduler)
    except KeyboardInterrupt:
        raise Interrupted(f"the designs and RIRs finished so far are kept{kept}; the same "
                          "command resumes from them") from None
    print(summary_text(result, time.perf_counter() - t0))
    return 0


def main(argv=None) -> int:
    """``python -m sim.run``: exit status 0, 2 (bad input), 130 (Ctrl-C) or 1 (a bug)."""
    return run_cli(_main, argv, prog="sim.run")
