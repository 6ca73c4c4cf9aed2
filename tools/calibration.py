"""Are the study's 95 % intervals calibrated? Each run's interval against the others' mean.

Runs the study of a scenario (``--quick`` by default) with ``--n-seeds`` seeds (the
scenario's seed, then seed + 1, ...; or ``--seeds``), each with the scenario's
repetitions (``study.quick_repetitions`` for a quick run, else ``study.repetitions``;
``--repetitions`` overrides both), and for every ``gains.csv`` row (theta_int, target
azimuth, method) and every run asks whether the run's 95 % t interval over its
repetitions holds the mean of the other runs' gains. For calibrated intervals over R
repetitions and S runs the share is :func:`sim.stats.holds_mean_probability`
``(R, S - 1)``: 0.944 for R = 3, S = 8, 0.937 for R = 8; intervals 2x too narrow give
0.818 for R = 3 (simulated in ``tests/test_stats.py``). This check has the power that
"agree within the combined intervals" (``tools/seed_agreement.py``) lacks: that one
passes about 99 % of calibrated pairs and 95 % of pairs 1.5x too narrow.

Exit 1 when the share lies outside ``--min-held`` .. ``--max-held`` (default 0.88 ..
0.995) or the median half-width exceeds ``--max-half-width`` (default 0.6 dB), else 0::

    PYTHONPATH=. nice python tools/calibration.py scenarios/two_speaker.yaml \\
        --n-seeds 8 --out-dir out/calibration

Each run's ``gains.csv`` is written to ``--out-dir`` as ``gains_seed<seed>.csv`` (its
per-scene table as ``scenes_seed<seed>.csv``) as soon as it is done; a seed whose file
is already there is not run again (an interrupted check resumes), and ``--no-run`` only
evaluates the files there (with the repetitions their ``n_repetitions`` says).

``--by-talkers`` prints the mean gains per talker pair of those runs, ``--simulate``
fits :class:`PairModel` to them (each repetition's values = its talker pair's effect +
a residual vector; :func:`pair_model`) and simulates the check for several
repetitions per run (:func:`simulate_check`), with the pairs as drawn, with normal
effects of the same covariance and with distinct pairs within a run (a balanced
draw); it also tests the residuals for a run effect::

    PYTHONPATH=. python tools/calibration.py scenarios/two_speaker.yaml --by-talkers \\
        --out-dir out/calibration
    PYTHONPATH=. python tools/calibration.py scenarios/two_speaker.yaml --simulate \\
        --out-dir out/calibration

What it measured for ``scenarios/two_speaker.yaml`` (docs/measurements.md): the talker
pair explains almost all of the 1-D gain's spread between repetitions (pair effects'
sd 1.21 dB, residual 0.22 dB; 2-D 0.25 and 0.19 dB), no run effect (p = 0.35 and
0.13), and the check's share of eight runs has a standard deviation of about 4.6
points, since a run's talker pairs move all its rows together: calibrated intervals
pass 88-99.5 % in only about 82 % of checks of eight seeds. Eight repetitions per
quick run (``quick_repetitions: 8``) are the fewest whose median half-width stays
under 0.6 dB in nearly every simulated check (97 %; 77 % for 6).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from sim.checks import writable_dir
from sim.cli import Parser, run_cli
from sim.evaluate.plan import with_repetitions
from sim.scenario import load_scenario
from sim.scenario.study import MAX_REPETITIONS
from sim.stats import CONFIDENCE, holds_mean_probability

KEYS = ["theta_int_deg", "target_azimuth_deg", "method"]
#: Repetitions per run that ``--simulate`` tries.
SIMULATED_REPETITIONS = (3, 4, 5, 6, 8, 10, 12)


def held_share(tables: list[pd.DataFrame], value: str = "gain_db",
               low: str = "ci95_low_db", high: str = "ci95_high_db") -> dict:
    """How often each run's interval holds the mean of the other runs' values.

    Parameters
    ----------
    tables : list of pandas.DataFrame
        One :func:`sim.evaluate.tables.gains_table` per run (>= 2), the same rows.

    Returns
    -------
    dict
        ``held`` (share of (run, row) pairs whose interval holds the others' mean),
        ``median_half_width`` (over all runs' rows, in the value's unit), ``rows``
        (per run), ``runs``, and ``per_run`` (each run's share).
    """
    if len(tables) < 2:
        raise ValueError("the calibration check needs at least two runs")
    idx = tables[0].set_index(KEYS).index
    est = np.stack([t.set_index(KEYS).loc[idx, value].to_numpy() for t in tables])
    lo = np.stack([t.set_index(KEYS).loc[idx, low].to_numpy() for t in tables])
    hi = np.stack([t.set_index(KEYS).loc[idx, high].to_numpy() for t in tables])
    s = len(tables)
    others = (est.sum(axis=0, keepdims=True) - est) / (s - 1)
    held = (lo <= others) & (others <= hi)
    return dict(held=float(held.mean()), median_half_width=float(np.median((hi - lo) / 2)),
                rows=int(est.shape[1]), runs=s, per_run=held.mean(axis=1).tolist())


def repetition_gains(out: Path, scenario, quick: bool,
                     option: str = "--by-talkers") -> pd.DataFrame:
    """Every run's repetition values of every ``gains.csv`` row, with the repetition's
    talker pair: from the runs' ``scenes_seed*.csv`` and each run's speech draw
    (:func:`sim.evaluate.plan.speech_manifest` with the repetitions the file holds).

    Returns
    -------
    pandas.DataFrame
        Columns ``seed, repetition, target, interferer`` (voice specs), :data:`KEYS`
        and ``gain_db`` (the method's fwSegSNR minus the input's, mean over the row's
        interferer azimuths, dB): one row per run, repetition and gains row.
    """
    from sim.evaluate.plan import speech_manifest, study_plan

    parts = []
    for f in sorted(out.glob("scenes_seed*.csv")):
        seed = int(f.stem.removeprefix("scenes_seed"))
        scenes = pd.read_csv(f)
        run = with_repetitions(scenario, int(scenes.repetition.max()) + 1)
        plan = study_plan(run.model_copy(update={"seed": seed}), quick=quick)
        voice = speech_manifest(plan).groupby(["repetition", "role"]).voice.first().unstack()
        for m in plan.methods:
            g = (scenes[f"{m}_db"] - scenes.input_db).groupby(
                [scenes.repetition] + [scenes[k] for k in KEYS[:2]]).mean()
            g = g.rename("gain_db").reset_index().assign(method=m, seed=seed)
            g["target"] = g.repetition.map(voice["target"])
            g["interferer"] = g.repetition.map(voice["interferer"])
            parts.append(g)
    if not parts:
        raise ValueError(f"{option}: {out} holds no scenes_seed*.csv (made by a run "
                         "of this tool)")
    return pd.concat(parts, ignore_index=True)[
        ["seed", "repetition", "target", "interferer", *KEYS, "gain_db"]]


def talker_table(out: Path, scenario, quick: bool) -> pd.DataFrame:
    """One row per run, repetition and interferer elevation: its talker pair and its
    mean 1-D and 2-D gains over the input (dB), from :func:`repetition_gains`."""
    d = repetition_gains(out, scenario, quick)
    t = d.pivot_table(index=["seed", "repetition", "theta_int_deg", "target",
                             "interferer"], columns="method", values="gain_db",
                      aggfunc="mean").reset_index()
    return t.rename(columns={"rlsfi_1d": "gain_1d_db", "rlsfi_2d": "gain_2d_db"})


@dataclass(frozen=True)
class PairModel:
    """The repetition values of a study's gains rows as a talker-pair effect plus a
    residual (:func:`pair_model`).

    Attributes
    ----------
    mean : numpy.ndarray, shape (K,)
        Per gains row, the mean over all repetitions (dB).
    effects : numpy.ndarray, shape (P, K)
        Per ordered talker pair seen and row, its effect (dB), shrunk so that its
        spread is the between-pair variance rather than that plus the noise of a
        mean of few repetitions.
    residuals : numpy.ndarray, shape (Q, K)
        Per repetition (of a pair seen more than once), its values minus its pair's
        mean, scaled by ``sqrt(n / (n - 1))`` for a pair of ``n`` repetitions (dB):
        whole vectors, so the rows' correlation is kept.
    rows, pairs : list
        The rows' keys and the pairs' ``(target, interferer)``.
    residual_runs : numpy.ndarray, shape (Q,)
        The run (seed) of each residual vector.
    """

    mean: np.ndarray
    effects: np.ndarray
    residuals: np.ndarray
    rows: list
    pairs: list
    residual_runs: np.ndarray

    def run_effect(self, rows) -> tuple[float, float]:
        """One-way ANOVA of the residuals (mean over ``rows``, a boolean mask) between
        the runs: ``(F, p)``. Anything constant within a run but not between runs
        (a draw made once per run) would show as a small ``p``."""
        r = self.residuals[:, rows].mean(axis=1)
        groups = [r[self.residual_runs == s] for s in np.unique(self.residual_runs)]
        res = stats.f_oneway(*[g for g in groups if len(g)])
        return float(res.statistic), float(res.pvalue)


def pair_model(values: pd.DataFrame) -> PairModel:
    """Fit :class:`PairModel` to :func:`repetition_gains`'s table (>= 2 repetitions of
    at least one pair)."""
    d = values.assign(rep=values.seed.astype(str) + "/" + values.repetition.astype(str))
    y = d.pivot_table(index="rep", columns=KEYS, values="gain_db")
    pair = d.groupby("rep")[["target", "interferer"]].first().loc[y.index].apply(tuple,
                                                                                axis=1)
    mean = y.mean()
    raw = y.groupby(pair).mean() - mean
    n = pair.value_counts().loc[raw.index].astype(float)
    res = y - mean - raw.loc[pair].set_axis(y.index)
    keep = (n.loc[pair] > 1).to_numpy()
    if not keep.any():
        raise ValueError("--simulate: no talker pair was drawn twice; run more "
                         "repetitions or seeds")
    scale = np.sqrt(n.loc[pair] / (n.loc[pair] - 1).clip(lower=1)).to_numpy()
    runs = d.groupby("rep").seed.first().loc[y.index].to_numpy()[keep]
    res = res.to_numpy()[keep] * scale[keep, None]
    v_res = (res ** 2).mean(axis=0)
    v_raw = ((raw ** 2).mul(n, axis=0).sum() / n.sum()).to_numpy()
    shrink = np.sqrt(np.clip(1 - v_res * np.mean(1 / n) / np.maximum(v_raw, 1e-30), 0, 1))
    return PairModel(mean.to_numpy(), raw.to_numpy() * shrink, res, list(y.columns),
                     list(raw.index), runs)


def simulate_check(model: PairModel, repetitions: int, runs: int, n_checks: int,
                   seed: int, normal: bool = False,
                   distinct: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The calibration check (:func:`held_share`) of ``n_checks`` sets of ``runs``
    simulated runs of ``repetitions`` each: every repetition draws its pair uniformly
    among the model's (as :func:`sim.signals.speech_draw.draw_voices` does among a
    pool's ordered pairs) and a residual vector at random.

    ``normal``: the pair effects replaced by normal ones of the same covariance (what
    :func:`sim.stats.holds_mean_probability` assumes), to tell the few pairs' share of
    a shortfall from the check's sampling noise. ``distinct``: a balanced draw instead,
    distinct pairs within a run (without replacement; ``repetitions`` <= the pairs).

    Returns
    -------
    held, median_half_width : numpy.ndarray, shape (n_checks,)
    """
    rng = np.random.default_rng(seed)
    eff = model.effects - model.effects.mean(axis=0)
    p = len(eff)
    t = stats.t.ppf(0.5 + CONFIDENCE / 2, repetitions - 1)
    held, width = np.empty(n_checks), np.empty(n_checks)
    for k in range(n_checks):
        if normal:
            e = rng.standard_normal((runs, repetitions, p)) @ eff / np.sqrt(p)
        elif distinct:
            e = eff[np.argsort(rng.random((runs, p)), axis=1)[:, :repetitions]]
        else:
            e = eff[rng.integers(p, size=(runs, repetitions))]
        y = model.mean + e + model.residuals[rng.integers(len(model.residuals),
                                                          size=(runs, repetitions))]
        m = y.mean(axis=1)
        h = t * y.std(axis=1, ddof=1) / np.sqrt(repetitions)
        others = (m.sum(axis=0, keepdims=True) - m) / (runs - 1)
        held[k] = (np.abs(m - others) <= h).mean()
        width[k] = np.median(h)
    return held, width


def _print_simulation(model: PairModel, runs: int, args) -> None:
    is_1d = np.array([r[2] == "rlsfi_1d" for r in model.rows])
    print(f"{len(model.pairs)} talker pairs, {len(model.residuals)} residual vectors, "
          f"{len(model.rows)} rows; pair effects' sd 1-D {model.effects[:, is_1d].std():.2f}"
          f" dB, 2-D {model.effects[:, ~is_1d].std():.2f} dB; residuals' sd 1-D "
          f"{model.residuals[:, is_1d].std():.2f} dB, 2-D "
          f"{model.residuals[:, ~is_1d].std():.2f} dB")
    for name, rows in (("1-D", is_1d), ("2-D", ~is_1d)):
        f, p = model.run_effect(rows)
        print(f"{name} residuals between the runs (one-way ANOVA, a run effect would "
              f"show): F = {f:.2f}, p = {p:.2f}")
    for r in SIMULATED_REPETITIONS:
        for draw in ("pairs ", "normal", "distinct"):
            if draw == "distinct" and r > len(model.pairs):
                continue
            held, width = simulate_check(model, r, runs, args.n_checks, seed=r,
                                         normal=draw == "normal",
                                         distinct=draw == "distinct")
            ok_h = (held >= args.min_held) & (held <= args.max_held)
            ok_w = width <= args.max_half_width
            print(f"R = {r:2d}, {runs} runs, {draw}: held "
                  f"{100 * held.mean():.1f} % (sd {100 * held.std():.1f}; t intervals of "
                  f"normal values {100 * holds_mean_probability(r, runs - 1):.1f}), in "
                  f"range {100 * ok_h.mean():.0f} %; median half-width "
                  f"{np.median(width):.2f} dB, <= {args.max_half_width:g} in "
                  f"{100 * ok_w.mean():.0f} %; both {100 * (ok_h & ok_w).mean():.0f} % "
                  f"of {args.n_checks} checks")


def _print_talkers(d: pd.DataFrame) -> None:
    keys = ["theta_int_deg", "target", "interferer"]
    t = d.groupby(keys).agg(gain_1d_db=("gain_1d_db", "mean"),
                            gain_2d_db=("gain_2d_db", "mean"),
                            repetitions=("gain_1d_db", "size")).reset_index()
    print(t.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    for theta, g in d.groupby("theta_int_deg"):
        print(f"theta_int {theta:g} deg, {len(g)} repetitions: 1-D gain mean "
              f"{g.gain_1d_db.mean():.2f} dB, std {g.gain_1d_db.std():.2f} dB; 2-D gain "
              f"mean {g.gain_2d_db.mean():.2f} dB, std {g.gain_2d_db.std():.2f} dB")


def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", help="a study scenario (YAML)")
    p.add_argument("--n-seeds", type=int, default=8, help="runs: the scenario's seed, +1, ...")
    p.add_argument("--seeds", type=int, nargs="+", default=None, help="the seeds themselves")
    p.add_argument("--full", action="store_true", help="full-length speech, not --quick")
    p.add_argument("--repetitions", type=int, default=None, metavar="R",
                   help="repetitions per run, overriding the scenario's "
                   f"(study.quick_repetitions, or study.repetitions) (2..{MAX_REPETITIONS})")
    p.add_argument("--out-dir", default="out/calibration",
                   help="where each run's gains_seed<seed>.csv goes (and is reused)")
    p.add_argument("--no-run", action="store_true",
                   help="run nothing: evaluate the gains_seed*.csv of --out-dir")
    p.add_argument("--min-held", type=float, default=0.88)
    p.add_argument("--max-held", type=float, default=0.995)
    p.add_argument("--max-half-width", type=float, default=0.6, help="dB")
    p.add_argument("--by-talkers", action="store_true",
                   help="run nothing: the gains per talker pair of --out-dir's runs")
    p.add_argument("--simulate", action="store_true",
                   help="run nothing: fit the talker-pair model to --out-dir's runs and "
                   "simulate the check of --n-seeds runs for several repetitions")
    p.add_argument("--n-checks", type=int, default=2000,
                   help="simulated checks per setting of --simulate (100..100000)")
    args = p.parse_args(argv)
    out = Path(args.out_dir)
    if args.by_talkers:
        _print_talkers(talker_table(out, load_scenario(args.scenario), not args.full))
        return 0
    if args.simulate:
        if not 100 <= args.n_checks <= 100_000 or args.n_seeds < 2:
            raise ValueError(f"--n-checks {args.n_checks} / --n-seeds {args.n_seeds}: pass "
                             "100..100000 checks and at least 2 seeds")
        _print_simulation(pair_model(repetition_gains(out, load_scenario(args.scenario),
                                                      not args.full, "--simulate")),
                          args.n_seeds, args)
        return 0
    if args.no_run:
        files = sorted(out.glob("gains_seed*.csv"))
        if len(files) < 2:
            raise ValueError(f"--no-run: {out} holds {len(files)} gains_seed*.csv files; "
                             "the check needs at least two")
        tables = [pd.read_csv(f) for f in files]
        seeds = [f.stem.removeprefix("gains_seed") for f in files]
    else:
        if args.n_seeds < 2 and args.seeds is None:
            raise ValueError(f"--n-seeds {args.n_seeds}: pass at least 2")
        scenario = load_scenario(args.scenario)
        if args.repetitions is not None:
            if not 2 <= args.repetitions <= MAX_REPETITIONS:
                raise ValueError(f"--repetitions {args.repetitions}: pass 2.."
                                 f"{MAX_REPETITIONS} (an interval needs two)")
            scenario = with_repetitions(scenario, args.repetitions)
        seeds = args.seeds or [scenario.seed + k for k in range(args.n_seeds)]
        writable_dir(out, "--out-dir")
        from sim.evaluate.tables import gains_table
        from sim.study import run_study

        tables = []
        for seed in seeds:
            path = out / f"gains_seed{seed}.csv"
            if not path.is_file():
                t0 = time.perf_counter()
                run = run_study(scenario.model_copy(update={"seed": int(seed)}),
                                quick=not args.full, progress=False)
                run.scenes.to_csv(out / f"scenes_seed{seed}.csv", index=False,
                                  float_format="%.6f")
                gains_table(run.scenes, run.plan.methods).to_csv(path, index=False,
                                                                 float_format="%.6f")
                print(f"seed {seed}: {time.perf_counter() - t0:.0f} s", flush=True)
            tables.append(pd.read_csv(path))
    # the repetitions as the runs were made (the first run's; a mix is refused)
    counts = {int(n) for t in tables for n in t.get("n_repetitions", pd.Series([0]))}
    if len(counts) > 1:
        raise ValueError(f"{out}: its runs have {sorted(counts)} repetitions; one check "
                         "compares runs of one count (use another --out-dir)")
    reps = counts.pop()
    r = held_share(tables)
    expect = (f"; calibrated t intervals over {reps} repetitions give "
              f"{100 * holds_mean_probability(reps, r['runs'] - 1):.1f} %, 2x too narrow "
              f"{100 * holds_mean_probability(reps, r['runs'] - 1, 0.5):.1f} %"
              if reps and reps >= 2 else "")
    print(f"{r['runs']} runs (seeds {', '.join(map(str, seeds))}), {r['rows']} gains rows: "
          f"each run's 95 % interval holds the other runs' mean in {100 * r['held']:.1f} % "
          f"of the rows (criterion {100 * args.min_held:g}-{100 * args.max_held:g} %)"
          f"{expect}; median half-width {r['median_half_width']:.3f} dB (criterion <= "
          f"{args.max_half_width:g}); per run: "
          + ", ".join(f"{100 * h:.0f} %" for h in r["per_run"]))
    ok = args.min_held <= r["held"] <= args.max_held and \
        r["median_half_width"] <= args.max_half_width
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(run_cli(main, prog="calibration"))
