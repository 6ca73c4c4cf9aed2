"""tools/calibration.py: each run's interval against the other runs' mean."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from sim.stats import holds_mean_probability, mean_interval

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "tools" / "calibration.py"


def _tool():
    spec = importlib.util.spec_from_file_location("calibration", TOOL)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # its dataclass looks its module up
    spec.loader.exec_module(mod)
    return mod


def _tables(rng, n_runs, n_rows, reps, width_factor=1.0):
    """Gains tables of runs whose rows are t intervals over ``reps`` normal values
    (:func:`sim.stats.mean_interval`'s, vectorised; checked on one row below)."""
    out = []
    t = stats.t.ppf(0.975, reps - 1)
    for _ in range(n_runs):
        x = rng.normal(1.0 + 0.1 * np.arange(n_rows)[:, None], 0.3, (n_rows, reps))
        est, h = x.mean(axis=1), width_factor * t * x.std(axis=1, ddof=1) / np.sqrt(reps)
        iv = mean_interval(x[0])
        assert (iv.estimate, iv.half_width) == pytest.approx((est[0], h[0] / width_factor))
        out.append(pd.DataFrame({"theta_int_deg": 90.0, "target_azimuth_deg":
                                 np.arange(n_rows, dtype=float), "method": "m",
                                 "gain_db": est, "ci95_low_db": est - h,
                                 "ci95_high_db": est + h, "n_repetitions": reps}))
    return out


def test_held_share_is_what_calibrated_and_narrow_intervals_give():
    mod = _tool()
    rng = np.random.default_rng(5)
    # 8 runs x 2000 rows: binomial standard error 0.002 at 0.94, 0.003 at 0.82
    ok = mod.held_share(_tables(rng, 8, 2000, 3))
    assert ok["held"] == pytest.approx(holds_mean_probability(3, 7), abs=0.01)
    assert ok["runs"] == 8 and ok["rows"] == 2000 and len(ok["per_run"]) == 8
    # half-width of a t interval over 3 values of sd 0.3: E[s] = 0.886 sd, so about
    # 4.30 * 0.266 / sqrt(3) = 0.66 on average; the median somewhat below
    assert 0.45 < ok["median_half_width"] < 0.7
    narrow = mod.held_share(_tables(rng, 8, 2000, 3, 0.5))
    assert narrow["held"] == pytest.approx(holds_mean_probability(3, 7, 0.5), abs=0.012)
    with pytest.raises(ValueError, match="at least two runs"):
        mod.held_share(_tables(rng, 1, 3, 3))


def test_no_run_reads_the_saved_tables_and_exits_by_the_criteria(tmp_path):
    rng = np.random.default_rng(6)
    for seed, t in zip(range(8), _tables(rng, 8, 40, 3)):
        t.to_csv(tmp_path / f"gains_seed{seed}.csv", index=False)
    cmd = [sys.executable, str(TOOL), str(ROOT / "scenarios" / "two_speaker.yaml"),
           "--no-run", "--out-dir", str(tmp_path)]
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    p = subprocess.run(cmd + ["--max-half-width", "5"], capture_output=True, text=True,
                       timeout=120, env=env, cwd=ROOT)
    assert p.returncode == 0 and "8 runs" in p.stdout and "94.3 %" in p.stdout, p.stderr
    p = subprocess.run(cmd + ["--max-half-width", "0.01"], capture_output=True, text=True,
                       timeout=120, env=env, cwd=ROOT)
    assert p.returncode == 1
    p = subprocess.run(cmd[:-1] + [str(tmp_path / "empty")], capture_output=True,
                       text=True, timeout=120, env=env, cwd=ROOT)
    assert p.returncode == 2 and "Traceback" not in p.stderr and "--no-run" in p.stderr


def _pair_values(rng, effect, n_reps, n_rows, sd):
    """A :func:`repetition_gains`-like table: ``n_reps`` repetitions, each an ordered
    pair of 4 voices drawn uniformly, its rows' values ``row + effect[pair] + noise``."""
    pairs = [(a, b) for a in "ABCD" for b in "ABCD" if a != b]
    rows = []
    for r in range(n_reps):
        t, i = pairs[rng.integers(len(pairs))]
        for k in range(n_rows):
            rows.append({"seed": r // 6, "repetition": r % 6, "target": t, "interferer": i,
                         "theta_int_deg": 90.0, "target_azimuth_deg": float(k),
                         "method": "rlsfi_1d", "gain_db": 0.1 * k + effect[(t, i)]
                         + rng.normal(0.0, sd)})
    return pd.DataFrame(rows), pairs


def test_pair_model_recovers_the_talker_effects_and_its_simulation_the_theory():
    mod = _tool()
    rng = np.random.default_rng(7)
    effect = {p: e for p, e in zip([(a, b) for a in "ABCD" for b in "ABCD" if a != b],
                                   rng.normal(0.0, 1.0, 12))}
    values, pairs = _pair_values(rng, effect, 240, 4, 0.2)
    m = mod.pair_model(values)
    assert sorted(m.pairs) == sorted(pairs) and m.effects.shape == (12, 4)
    true = np.array([effect[p] for p in m.pairs])
    # each pair's effect from about 20 repetitions of noise 0.2 dB: within 0.15 dB
    err = m.effects - (true - true.mean())[:, None]
    assert np.abs(err - err.mean(axis=0)).max() < 0.15
    assert m.residuals.std() == pytest.approx(0.2, rel=0.15)
    rows = np.ones(4, bool)
    assert m.run_effect(rows)[1] > 0.01               # no run effect in these values
    shifted = values.assign(gain_db=values.gain_db + 0.3 * (values.seed % 2))
    assert mod.pair_model(shifted).run_effect(rows)[1] < 1e-3     # one half 0.3 dB up
    # normal effects of the same covariance: the simulated check gives what
    # holds_mean_probability computes (2000 checks x 8 runs x 4 correlated rows: the
    # share's standard error about 0.001 -- 0.002)
    held, width = mod.simulate_check(m, 6, 8, 2000, seed=1, normal=True)
    assert held.mean() == pytest.approx(holds_mean_probability(6, 7), abs=0.006)
    assert np.all(width > 0)
    # distinct pairs within a run (a balanced draw): the run means vary less than the
    # t interval, made for independent draws, allows: it holds more than calibrated
    balanced, _ = mod.simulate_check(m, 6, 8, 1000, seed=3, distinct=True)
    assert balanced.mean() > holds_mean_probability(6, 7) + 0.02


def test_simulated_check_of_a_skewed_talker_factor_holds_less_than_normal_theory():
    """One pair of twelve 3 dB above the rest (as kal16 / slt lifts the 1-D gain):
    t intervals over 3 repetitions, most of which miss that pair, hold the others'
    mean less often than normal values would."""
    mod = _tool()
    rng = np.random.default_rng(8)
    pairs = [(a, b) for a in "ABCD" for b in "ABCD" if a != b]
    effect = {p: (3.0 if k == 0 else 0.0) for k, p in enumerate(pairs)}
    m = mod.pair_model(_pair_values(rng, effect, 360, 3, 0.1)[0])
    skewed, _ = mod.simulate_check(m, 3, 8, 2000, seed=2)
    normal, _ = mod.simulate_check(m, 3, 8, 2000, seed=2, normal=True)
    assert normal.mean() == pytest.approx(holds_mean_probability(3, 7), abs=0.01)
    assert skewed.mean() < normal.mean() - 0.03


def test_quick_runs_have_their_own_repetitions_and_an_override_sets_both():
    from sim.evaluate.plan import study_plan, study_repetitions, with_repetitions
    from sim.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "two_speaker.yaml")
    assert sc.study.quick_repetitions == 8 and sc.study.repetitions == 3
    assert study_plan(sc, quick=True).repetitions == 8
    assert study_plan(sc).repetitions == 3 and study_repetitions(sc) == 3
    two = with_repetitions(sc, 2)
    assert study_plan(two, quick=True).repetitions == study_plan(two).repetitions == 2
    plain = sc.model_copy(update={"study": sc.study.model_copy(
        update={"quick_repetitions": None})})
    assert study_repetitions(plain, quick=True) == 3


def test_simulate_and_by_talkers_read_the_runs_scenes(tmp_path):
    """Fake scene tables of 4 runs x 6 repetitions whose gains follow the real draw's
    talker pairs: --by-talkers and --simulate find the pairs; too few is one line."""
    from sim.evaluate.plan import speech_manifest, study_plan, with_repetitions
    from sim.scenario import load_scenario

    sc = with_repetitions(load_scenario(ROOT / "scenarios" / "two_speaker.yaml"), 6)
    rng = np.random.default_rng(9)
    lift = {"builtin:slt": 0.0, "builtin:rms": 1.0, "builtin:awb": 2.0, "builtin:kal16": 3.0}
    for seed in range(4):
        v = speech_manifest(study_plan(sc.model_copy(update={"seed": seed}), quick=True))
        v = v.groupby(["repetition", "role"]).voice.first().unstack()
        rows = [{"repetition": r, "theta_int_deg": th, "target_azimuth_deg": az,
                 "interferer_azimuth_deg": ia, "input_db": 0.0,
                 "rlsfi_1d_db": lift[v.target[r]] + rng.normal(0, 0.1),
                 "rlsfi_2d_db": 3.0 + rng.normal(0, 0.1)}
                for r in range(6) for th in (90.0, 73.3) for az in (0.0, 90.0)
                for ia in (45.0, 135.0)]
        pd.DataFrame(rows).to_csv(tmp_path / f"scenes_seed{seed}.csv", index=False)
    mod = _tool()
    t = mod.talker_table(tmp_path, sc, quick=True)
    assert len(t) == 4 * 6 * 2
    assert np.allclose(t.gain_1d_db, t.target.map(lift), atol=0.2)
    cmd = [sys.executable, str(TOOL), str(ROOT / "scenarios" / "two_speaker.yaml"),
           "--out-dir", str(tmp_path)]
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    p = subprocess.run(cmd + ["--simulate", "--n-checks", "100"], capture_output=True,
                       text=True, timeout=300, env=env, cwd=ROOT)
    assert p.returncode == 0 and "R =  8, 8 runs, pairs" in p.stdout, p.stderr
    p = subprocess.run(cmd + ["--simulate", "--n-checks", "5"], capture_output=True,
                       text=True, timeout=120, env=env, cwd=ROOT)
    assert p.returncode == 2 and "Traceback" not in p.stderr and "--n-checks" in p.stderr
