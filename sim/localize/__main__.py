"""``python -m sim.localize``: LOCATA-style tasks and the study scenes' localisation.

Usage::

    python -m sim.localize tasks SCENARIO --out DIR [--task K ...] [--realisations R]
                                 [--mismatch] [--duration S] [--method NAME ...]
    python -m sim.localize scenes SCENARIO --out DIR [--scene K ...] [--duration S]

``tasks`` runs the tasks of the scenario's ``localization`` section (all, or those
given): per task ``DIR/task<K>/doa.csv`` (long form: task, scene, frame_s, source, true
and estimated azimuth/theta, error_deg, method, detection), ``tracking.csv`` (the
confirmed tracks per frame and the OSPA distance), ``doa.png`` (estimates and tracks
against the truth) and ``table.csv``; ``DIR/table.csv`` holds the table of every
finished task folder in DIR (per task and method: errors, detection rates, OSPA) of the
first realisation. Every task then runs over ``--realisations`` R (default 5)
realisations (speech, tail, positions; :mod:`sim.locata.task_runs`), scored with
LOCATA's measures (:mod:`sim.localize.locata`); ``--mismatch`` adds the perturbed heads
the room renders with (model mismatch). ``DIR/task<K>/locata_realisations.csv``: one row
per method, mismatch and realisation; ``DIR/locata_realisations.csv`` all of them and
``DIR/locata.csv`` each measure's mean with its 95 % interval over the realisations. The
number of talkers is never given. A rerun into DIR resumes: a task whose folder is
finished with the same scenario, code, realisations and mismatch is kept, not
recomputed, and a task interrupted during its realisations resumes after the last
render written (:mod:`sim.locata.resume`).

``scenes`` localises scenes of a study scenario (all, or those given): the target's
reverberant image alone (one source) and the mixture (two; by default
``estimate_doa``'s default, the modes of 64 ms votes; ``--vote-frame S``: of S-s
frames; ``--one-spectrum``: the two peaks of one spectrum), every method;
``DIR/doa_scenes.csv`` per scene and method, ``DIR/counts.csv`` (scenes with the target
alone within 5 deg and both talkers within 10 deg).

Exit status 0, 2 (bad input; one line naming it), 130 (Ctrl-C) or 1 (a bug).
"""

from __future__ import annotations

import sys

import pandas as pd

from sim.checks import output_dir, writable_dir
from sim.cli import Interrupted, Parser, run_cli
from sim.localize.estimate import AUTO
from sim.localize.registry import LOCALIZERS
from sim.locata.figures import plot_task
from sim.locata.resume import (
    ROWS,
    code_fingerprint_of_tasks,
    collect_tables,
    is_finished,
    mark_finished,
    mark_started,
    resumable_rows,
    task_fingerprint,
)
from sim.locata.scenes import localise_scene, scene_counts
from sim.locata.task_runs import MISMATCHES, interval_table, run_task
from sim.locata.tasks import render_task, score_task, summary_table, task_scenario
from sim.scenario import load_scenario
from sim.scene import build_head, build_room

__all__ = ["main"]

_MAX_DURATION_S = 60.0


def _parser() -> Parser:
    p = Parser(prog="python -m sim.localize",
               description="Localisation and tracking on the head: LOCATA-style tasks, "
               "and the study scenes' DOA errors.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    t = sub.add_parser("tasks", help="run the tasks of a scenario's 'localization' section")
    t.add_argument("scenario", help="scenario YAML file with a 'localization' section")
    t.add_argument("--out", required=True, type=output_dir, help="output directory (required)")
    t.add_argument("--task", type=int, nargs="+", help="task numbers (default: every task)")
    t.add_argument("--realisations", type=int, default=5,
                   help="realisations per task (speech, tail, positions; default 5)")
    t.add_argument("--mismatch", action="store_true",
                   help="also render with perturbed heads (model mismatch; default: off)")
    t.add_argument("--duration", type=float, default=None, metavar="S",
                   help="seconds of speech per task (default: the section's duration_s)")
    t.add_argument("--method", nargs="+", default=None, metavar="NAME",
                   help="localisers, names of sim.localize.LOCALIZERS (default: the "
                   "section's methods)")
    s = sub.add_parser("scenes", help="localise the scenes of a study scenario")
    s.add_argument("scenario", help="study scenario YAML file")
    s.add_argument("--out", required=True, type=output_dir, help="output directory (required)")
    s.add_argument("--scene", type=int, nargs="+", help="scene indices (default: all)")
    s.add_argument("--duration", type=float, default=4.0,
                   help="seconds of speech localised (default 4)")
    s.add_argument("--method", nargs="+", default=None, metavar="NAME",
                   help="localisers: names of sim.localize.LOCALIZERS, the package's own "
                   "and the scenario's plugins' (default: all)")
    s.add_argument("--vote-frame", type=float, default=None, metavar="S",
                   help="localise the mixture from the votes of frames S s long "
                   "(estimate_doa's vote_frame_s; default: estimate_doa's default, "
                   "64 ms votes)")
    s.add_argument("--one-spectrum", action="store_true",
                   help="the two strongest peaks of one spectrum instead of votes "
                   "(default: off)")
    return p


def _tasks(args) -> int:
    sc = load_scenario(args.scenario)
    if sc.localization is None:
        raise ValueError(f"{args.scenario}: has no 'localization' section (see "
                         "scenarios/locata_tasks.yaml)")
    cfg = sc.localization
    upd = {}
    if args.duration is not None:
        if not cfg.frame_s <= args.duration <= _MAX_DURATION_S:
            raise ValueError(f"--duration must lie in [frame_s = {cfg.frame_s:g}, "
                             f"{_MAX_DURATION_S:g}] s, got {args.duration:g}")
        upd["duration_s"] = float(args.duration)
    if args.method is not None:
        bad = [m for m in args.method if m not in LOCALIZERS]
        if bad:
            raise ValueError(f"--method {bad[0]}: not a localiser; pass names of "
                             f"{', '.join(LOCALIZERS)}")
        upd["methods"] = list(dict.fromkeys(args.method))
    if upd:                     # part of the task's scenario, so of its fingerprint too
        cfg = cfg.model_copy(update=upd)
        sc = sc.model_copy(update={"localization": cfg})
    known = {t.task: t for t in cfg.tasks}
    wanted = args.task or list(known)
    bad = [k for k in wanted if k not in known]
    if bad:
        raise ValueError(f"--task {bad[0]}: {args.scenario} has tasks "
                         f"{', '.join(map(str, known))}")
    tasks = [known[k] for k in dict.fromkeys(wanted)]
    if not 1 <= args.realisations <= 50:
        raise ValueError(f"--realisations must lie in [1, 50], got {args.realisations}")
    for t in tasks:
        task_scenario(sc, t)                    # bad names fail before any work
    out = writable_dir(args.out, "--out")
    # the realisations and the mismatch are part of what a finished folder holds
    code = f"{code_fingerprint_of_tasks()}|R{args.realisations}|M{int(args.mismatch)}"
    prints = {t.task: task_fingerprint(task_scenario(sc, t), t, code) for t in cfg.tasks}
    done, locata = [], []
    try:
        for t in tasks:
            d = out / f"task{t.task}"
            if is_finished(d, prints[t.task]) and (d / ROWS).is_file():
                print(f"task {t.task}: finished in {d} (same scenario and code), kept")
                locata.append(pd.read_csv(d / ROWS))
                done.append(t.task)
                continue
            kept = resumable_rows(d, prints[t.task])
            first = None
            if kept is None:
                render = render_task(sc, t)
                doa, trk = score_task(render, cfg)
                table = summary_table(doa, trk)
                d = writable_dir(d, "--out")    # made once its work is done: no empty folder
                doa.to_csv(d / "doa.csv", index=False, float_format="%.4f")
                trk.to_csv(d / "tracking.csv", index=False, float_format="%.4f")
                table.to_csv(d / "table.csv", index=False, float_format="%.4f")
                plot_task(d / "doa.png", doa, trk, f"task {t.task}: {', '.join(t.sources)}"
                          f"{', moving' if t.moving_sources else ''}"
                          f"{', moving head' if t.moving_head else ''}")
                mark_started(d, prints[t.task], t.task)
                first = (render, trk)
            else:
                print(f"task {t.task}: resuming in {d} ({len(kept)} rows of its "
                      "realisations kept)")
            run_task(sc, t, lambda r: score_task(r, cfg), args.realisations,
                     MISMATCHES if args.mismatch else MISMATCHES[:1],
                     first=first, save=d / ROWS, done=kept)
            # read back as written, so that a resumed run gives the same bytes
            locata.append(pd.read_csv(d / ROWS))
            mark_finished(d, prints[t.task], t.task)
            done.append(t.task)
            print(f"task {t.task}: wrote {d}/doa.csv, tracking.csv, table.csv, doa.png, "
                  "locata_realisations.csv")
    except KeyboardInterrupt:
        raise Interrupted(f"finished tasks {done} are in {out} (a rerun keeps them, and "
                          "resumes an unfinished task's realisations)" if done else
                          f"no task finished (a rerun into {out} resumes the realisations "
                          "already written)") from None
    table, left = collect_tables(out, prints)          # every finished folder present
    for k, why in left.items():
        print(f"task{k}: left out of {out / 'table.csv'}: {why}", file=sys.stderr)
    table.to_csv(out / "table.csv", index=False, float_format="%.4f")
    print(table.round(3).to_string(index=False))
    runs = pd.concat(locata, ignore_index=True)
    runs.to_csv(out / "locata_realisations.csv", index=False, float_format="%.5f")
    iv = interval_table(runs)
    iv.to_csv(out / "locata.csv", index=False, float_format="%.5f")
    print(iv.round(3).to_string(index=False))
    print(f"wrote {out}/table.csv, locata_realisations.csv, locata.csv")
    return 0


def _scenes(args) -> int:
    if not 0 < args.duration <= _MAX_DURATION_S:
        raise ValueError(f"--duration must lie in (0, {_MAX_DURATION_S:g}] s, got "
                         f"{args.duration:g}")
    if args.vote_frame is not None and not 0 < args.vote_frame <= args.duration / 2:
        raise ValueError(f"--vote-frame must lie in (0, duration / 2 = "
                         f"{args.duration / 2:g}] s, got {args.vote_frame:g}")
    from sim.localize.frames import DEFAULT_NFFT

    sc = load_scenario(args.scenario)
    frame = DEFAULT_NFFT / sc.fs                 # the localisers' STFT frame, s
    for opt, v in (("--duration", args.duration), ("--vote-frame", args.vote_frame)):
        if v is not None and v < frame:
            raise ValueError(f"{opt} {v:g} s is shorter than one STFT frame of the "
                             f"localisers ({DEFAULT_NFFT} samples = {frame:g} s at "
                             f"fs = {sc.fs} Hz); pass >= {frame:g}")
    n = sc.n_scenes
    if sc.study is None or n < 1:
        raise ValueError(f"{args.scenario}: needs a 'study' grid (its scenes are localised)")
    wanted = args.scene if args.scene is not None else list(range(n))
    bad = [k for k in wanted if not 0 <= k < n]
    if bad:
        raise ValueError(f"--scene {bad[0]} is out of range: {args.scenario} has {n} "
                         f"scenes (0..{n - 1})")
    methods = list(LOCALIZERS) if args.method is None else list(dict.fromkeys(args.method))
    bad = [m for m in methods if m not in LOCALIZERS]
    if bad:
        raise ValueError(f"--method {bad[0]}: not a localiser; pass names of "
                         f"{', '.join(LOCALIZERS)} (a plugin's once the scenario lists it)")
    out = writable_dir(args.out, "--out")
    head = build_head(sc)
    room = build_room(sc, head)
    rows = []
    try:
        for k in dict.fromkeys(wanted):
            rows += localise_scene(sc, k, methods, duration_s=args.duration, head=head,
                                   room=room, vote_frame_s=None if args.one_spectrum else
                                   (AUTO if args.vote_frame is None else args.vote_frame))
    except KeyboardInterrupt:
        raise Interrupted("no file written (the table is written at the end)") from None
    table = pd.DataFrame(rows)
    table.to_csv(out / "doa_scenes.csv", index=False, float_format="%.4f")
    counts = scene_counts(table)
    counts.to_csv(out / "counts.csv", index=False, float_format="%.4f")
    print(counts.round(2).to_string(index=False))
    print(f"wrote {out}/doa_scenes.csv, {out}/counts.csv")
    return 0


def _main(argv=None) -> int:
    args = _parser().parse_args(argv)
    return _tasks(args) if args.command == "tasks" else _scenes(args)


def main(argv=None) -> int:
    """``python -m sim.localize``: exit status 0, 2, 130 or 1."""
    return run_cli(_main, argv, prog="sim.localize")


if __name__ == "__main__":
    sys.exit(main())
