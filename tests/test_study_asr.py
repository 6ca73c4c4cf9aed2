"""The metric ``asr`` in the study: columns, asr.csv, figure, listening page, errors."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import soundfile as sf
from chromium import CHROMIUM, check_page

from sim.cache import Cache
from sim.evaluate.asr import (
    ASR_SCORES,
    asr_columns,
    asr_signals,
    asr_table,
    assign_utterances,
)
from sim.scenario import ScenarioError, load_scenario
from sim.study import run_study
from sim.study.page import listening_scenes

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "two_speaker.yaml"
METHODS = ("rlsfi_1d", "rlsfi_2d")


def _scenario(tmp_path: Path, target: str | None = None, name="asr.yaml") -> Path:
    text = SCENARIO.read_text().replace("metrics: [fwsegsnr, si_sdr]",
                                        "metrics: [fwsegsnr, si_sdr, asr]")
    text = text.replace("repetitions: 3", "repetitions: 2")     # keeps the suite short
    text = text.replace("quick_repetitions: 8", "quick_repetitions: 2")   # (quick runs)
    if target is not None:
        text = text.replace("target: builtin:slt", f"target: {target}")
    p = tmp_path / name
    p.write_text(text)
    return p


def _keep(s):   # frontal target; the nearest and the farthest interferer, both heights
    return s.target_azimuth_deg == 90.0 and s.interferer_azimuth_deg in (105.0, 165.0)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    base = tmp_path_factory.mktemp("asr")
    res = run_study(load_scenario(_scenario(base)), quick=True, out_dir=base / "out",
                    progress=False, cache=Cache(base / "cache"), scene_filter=_keep)
    return res, base / "out", base


@pytest.mark.slow
def test_asr_csv_long_form(run):
    res, out, _ = run
    t = pd.read_csv(out / "asr.csv")
    assert list(t.columns) == ["theta_int_deg", "target_azimuth_deg", "signal", *ASR_SCORES,
                               "n_utterances", "ci95_low", "ci95_high"]
    # two repetitions, each with its own utterances, dealt out over a row's scenes:
    # every fitting utterance once per row and signal
    s = res.scenes
    per_row = s.groupby(["theta_int_deg", "repetition"]).asr_n_utterances.sum()
    n_fit = res.info["asr_utterances_per_signal"]["target"]
    assert (per_row.groupby("theta_int_deg").sum() == n_fit).all()
    assert (t.n_utterances == n_fit).all()
    assert ((t.ci95_low <= t.keyword_accuracy) & (t.keyword_accuracy <= t.ci95_high)).all()
    assert (t.ci95_high - t.ci95_low).max() > 0
    d = pd.read_csv(out / "asr_differences.csv")
    assert set(d.condition) == {"theta_int = 90 deg", "theta_int = 73.3 deg", "all scenes"}
    assert ((d.ci95_low <= d.difference) & (d.difference <= d.ci95_high)).all()
    sig = ["dry", "target_image", "input", "rlsfi_1d", "rlsfi_1d_target_image", "rlsfi_2d",
           "rlsfi_2d_target_image"]
    assert asr_signals(METHODS) == sig
    assert list(t.signal) == sig * 2 and list(t.theta_int_deg) == [90.0] * 7 + [73.3] * 7
    assert t[list(ASR_SCORES)].min().min() >= 0 and t[["keyword_accuracy",
                                                        "word_accuracy"]].max().max() <= 1
    assert set(asr_columns(METHODS)) <= set(s.columns)
    # the table pools the per-utterance scores; a scene's columns pool its own share,
    # so the row is the mean of the scenes' columns weighted by their utterances
    u = pd.read_csv(out / "asr_utterances.csv")
    pd.testing.assert_frame_equal(u, res.asr_utterances, check_dtype=False)
    np.testing.assert_allclose(t.keyword_accuracy.to_numpy(),     # asr.csv: 6 decimals
                               asr_table(u, METHODS, res.plan.seed).keyword_accuracy,
                               atol=5e-7 + 1e-12, rtol=0)
    w = s.asr_n_utterances
    for theta in (90.0, 73.3):
        part = s.theta_int_deg == theta
        for sg, k in (("input", "keyword_accuracy"), ("rlsfi_2d", "wer"),
                      ("rlsfi_1d_target_image", "word_accuracy")):
            got = t[(t.signal == sg) & (t.theta_int_deg == theta)][k].item()
            assert got == pytest.approx(np.average(s[f"{sg}_{k}"][part], weights=w[part]),
                                        abs=1e-6)   # asr.csv: 6 decimals
    # differences: paired, the pooled difference of the two signals' hits
    all_ = d[(d.condition == "all scenes") & (d.signal == "rlsfi_2d") & (d.minus == "input")]
    hits = u.pivot_table(index=["repetition", "theta_int_deg", "interferer_azimuth_deg",
                                "utterance"], columns="signal", values="keyword_hits")
    assert all_.difference.item() == pytest.approx(
        (hits.rlsfi_2d - hits.input).mean() / 2, abs=5e-7 + 1e-12)   # 6 decimals
    assert (all_.n_utterances == n_fit).all()


@pytest.mark.slow
def test_each_scene_scores_its_own_utterances_once(run):
    res, _, _ = run
    u = res.asr_utterances
    n_fit = res.info["asr_utterances_per_signal"]["target"]
    for (rep, theta, sg), part in u.groupby(["repetition", "theta_int_deg", "signal"]):
        ids = part.utterance.to_numpy()      # one row per utterance: never twice
        assert sorted(ids) == list(range(len(ids))), (rep, theta, sg)
    per_signal = u.groupby(["repetition", "theta_int_deg", "signal"]).size()
    assert per_signal.groupby(["theta_int_deg", "signal"]).sum().eq(n_fit).all()
    # paired: every signal of a scene scores the same utterances
    keys = ["repetition", "theta_int_deg", "interferer_azimuth_deg"]
    for _, part in u.groupby(keys):
        sets = part.groupby("signal").utterance.apply(frozenset)
        assert sets.nunique() == 1 and len(sets) == 7
    # a shared signal (the target alone) is recognised once: its score of an utterance
    # is the same in both rows, where different scenes score it
    img = u[u.signal == "rlsfi_1d_target_image"].pivot_table(
        index=["repetition", "utterance"], columns="theta_int_deg", values="word_hits")
    assert (img[90.0] == img[73.3]).all()


@pytest.mark.slow
def test_seed_agreement_split_half_keeps_every_scene(run):
    res, out, base = run
    tool = ROOT / "tools" / "seed_agreement.py"
    spec = importlib.util.spec_from_file_location("seed_agreement", tool)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    a, b = mod.split_half(res.asr_utterances, METHODS)
    n_fit = res.info["asr_utterances_per_signal"]["target"]
    assert (a.n_utterances + b.n_utterances == n_fit).all() and (a.n_utterances > 0).all()
    cmd = [sys.executable, str(tool), str(base / "asr.yaml"), "--split-half"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}        # this checkout's sim, as tools/ use
    p = subprocess.run(cmd + [str(out)], cwd=ROOT, capture_output=True, text=True,
                       timeout=120, env=env)
    assert p.returncode in (0, 1) and "14 rows" in p.stdout, p.stderr
    p = subprocess.run(cmd + [str(base / "nothing")], cwd=ROOT, capture_output=True,
                       text=True, timeout=120, env=env)
    assert p.returncode == 2 and "asr_utterances.csv" in p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.slow
def test_asr_separates_input_and_2d_and_ceilings_bound_the_mixtures(run):
    # Measured (quick run, 17 utterances per signal over the 2 repetitions, whose
    # talker pairs the voice pool draws: slt/rms, then kal16/slt): 2-D minus input
    # +14.7 points (theta_int 90) and +17.6 (73.3); with slt/rms alone it was > 20
    # points (docs/measurements.md); asserted > 10
    res, out, _ = run
    t = pd.read_csv(out / "asr.csv").set_index(["theta_int_deg", "signal"])
    assert (res.scenes.dry_word_accuracy >= 0.95).all()
    for theta in (90.0, 73.3):
        r = t.loc[theta]
        assert r.keyword_accuracy["rlsfi_2d"] >= r.keyword_accuracy["input"] + 0.1, \
            (theta, r.keyword_accuracy.to_dict())
        for c, img in (("input", "target_image"), ("rlsfi_1d", "rlsfi_1d_target_image"),
                       ("rlsfi_2d", "rlsfi_2d_target_image")):
            assert r.word_accuracy[img] >= r.word_accuracy[c], (theta, c)


@pytest.mark.slow
def test_report_files_and_page_in_chromium(run):
    res, out, base = run
    names = {Path(f).name for f in res.files}
    assert {"asr.csv", "asr.md", "asr.png", "index.html", "clean_target.flac",
            "speech_manifest.csv"} <= names
    # the manifest says what the recogniser scored: every scored target utterance is
    # one of the manifest's, in its repetition and voice folder
    m = pd.read_csv(out / "speech_manifest.csv")
    assert list(m.columns) == ["repetition", "role", "source", "voice", "utterance",
                               "start_s", "end_s", "complete"]
    said = {(r.repetition, r.utterance) for r in m[m.role == "target"].itertuples()}
    scored = {(r.repetition, r.file.rsplit(".", 1)[0])
              for r in res.asr_utterances.itertuples()}
    assert scored and scored <= said
    audio = sorted((out / "audio").glob("*.flac"))
    assert len(audio) == 1 + 3 * 3          # clean target + 3 scenes x (input, 1-D, 2-D)
    x, fs = sf.read(audio[0])
    assert fs == 16000 and len(x) == 6 * 16000
    html = (out / "index.html").read_text()
    assert "Speech recognition" in html and "Comparison with the study" in html
    if CHROMIUM is None:
        pytest.skip("chromium not installed (Debian: apt-get install chromium)")
    rep = check_page(out / "index.html", base / "screenshot.png")
    assert rep.problems == []
    assert len(rep.images) == 3 and len(rep.audio) == 3 * 4   # (input, 1-D, 2-D, clean)


@pytest.mark.slow
def test_scores_do_not_depend_on_the_worker_count(tmp_path):
    sc = load_scenario(_scenario(tmp_path))
    keep = lambda s: _keep(s) and s.theta_int_deg == 90.0  # noqa: E731
    a = run_study(sc, progress=False, cache=Cache(tmp_path / "c"), scene_filter=keep,
                  duration_s=6.0, workers=1)
    b = run_study(sc, progress=False, cache=Cache(tmp_path / "c"), scene_filter=keep,
                  duration_s=6.0, workers=2)
    cols = asr_columns(METHODS)
    assert a.scenes[cols].to_numpy().tobytes() == b.scenes[cols].to_numpy().tobytes()
    pd.testing.assert_frame_equal(a.asr_utterances, b.asr_utterances)


def test_assignment_covers_every_utterance_once_per_row_and_rotates():
    from sim.evaluate.plan import study_plan

    plan = study_plan(load_scenario(SCENARIO))          # 84 scenes, 14 rows of 6
    for n in (5, 8, 199, 200):
        got = assign_utterances(plan.scenes, {"target": n})
        assert set(got) == {s.index for s in plan.scenes}
        rows: dict = {}
        for s in plan.scenes:
            rows.setdefault((s.target_azimuth_deg, s.theta_int_deg), []).append(got[s.index])
        assert len(rows) == 14
        for shares in rows.values():
            flat = [i for share in shares for i in share]
            assert sorted(flat) == list(range(n))       # every utterance, none twice
            sizes = [len(share) for share in shares]
            assert max(sizes) - min(sizes) <= 1 and len(shares) == 6
        # the rows deal differently: utterance 0 goes to different interferers
        first = {k: next(j for j, sh in enumerate(v) if 0 in sh) for k, v in rows.items()}
        assert len(set(first.values())) == 6
        assert got == assign_utterances(plan.scenes, {"target": n})     # deterministic


def test_repetitions_override_of_sim_run_is_checked(tmp_path):
    p = subprocess.run([sys.executable, "-m", "sim.run", str(SCENARIO), "--repetitions", "0",
                        "--out", str(tmp_path / "o"), "--cache", "off"],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "--repetitions" in p.stderr and "Traceback" not in p.stderr
    from sim.run import _with_repetitions

    sc = _with_repetitions(load_scenario(SCENARIO), 1)
    assert sc.study.repetitions == 1 and load_scenario(SCENARIO).study.repetitions == 3


def test_listening_scenes_choice():
    class S:
        def __init__(self, i, az, th, iaz):
            self.index, self.target_azimuth_deg = i, az
            self.theta_int_deg, self.interferer_azimuth_deg = th, iaz

    scenes = [S(k, az, th, iaz) for k, (az, th, iaz) in enumerate(
        (az, th, iaz) for az in (60.0, 90.0) for th in (90.0, 73.3)
        for iaz in (15.0, 75.0, 105.0, 165.0))]
    got = [(s.target_azimuth_deg, s.theta_int_deg, s.interferer_azimuth_deg)
           for s in listening_scenes(scenes)]
    assert got == [(90.0, 90.0, 75.0), (90.0, 90.0, 165.0), (90.0, 73.3, 165.0)]


def test_speech_without_transcripts_is_refused_before_work(tmp_path):
    voice = tmp_path / "voice"
    voice.mkdir()
    t = np.arange(16000) / 16000
    sf.write(voice / "u1.wav", 0.1 * np.sin(2 * np.pi * 200 * t), 16000)
    path = _scenario(tmp_path, target="voice")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert "speech.target" in str(err.value) and "has no transcript" in str(err.value)
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "sim.run", str(path), "--out", str(out),
                        "--no-progress", "--cache", str(tmp_path / "c")],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "u1" in p.stderr and "Traceback" not in p.stderr
    assert not out.exists()
    (voice / "u1.txt").write_text("bin blue at eigh two now")
    assert "asr" in load_scenario(path).metrics


def test_asr_outside_the_study_is_refused(tmp_path):
    text = (ROOT / "scenarios" / "montecarlo.yaml").read_text()
    assert "metrics:" in text
    import re

    p = tmp_path / "mc.yaml"
    p.write_text(re.sub(r"metrics: \[[^\]]*\]", "metrics: [fwsegsnr, asr]", text))
    with pytest.raises(ScenarioError, match="'asr' is scored by the study only"):
        load_scenario(p)
