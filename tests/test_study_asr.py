"""The metric ``asr`` in the study: columns, asr.csv, figure, listening page, errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import soundfile as sf
from chromium import CHROMIUM, check_page

from sim.cache import Cache
from sim.scenario import ScenarioError, load_scenario
from sim.study import run_study
from sim.study.asr import ASR_SCORES, asr_columns, asr_signals, asr_table
from sim.study.page import listening_scenes

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "two_speaker.yaml"
METHODS = ("rlsfi_1d", "rlsfi_2d")


def _scenario(tmp_path: Path, target: str | None = None, name="asr.yaml") -> Path:
    text = SCENARIO.read_text().replace("metrics: [fwsegsnr, si_sdr]",
                                        "metrics: [fwsegsnr, si_sdr, asr]")
    text = text.replace("repetitions: 3", "repetitions: 2")     # keeps the suite short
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


def test_asr_csv_long_form(run):
    res, out, _ = run
    t = pd.read_csv(out / "asr.csv")
    assert list(t.columns) == ["theta_int_deg", "target_azimuth_deg", "signal", *ASR_SCORES,
                               "n_utterances", "ci95_low", "ci95_high"]
    # two repetitions, each with its own utterances: their sum per row; the Wilson
    # interval holds the estimate
    per_rep = res.scenes.groupby("repetition").asr_n_utterances.first()
    assert len(per_rep) == 2 and (t.n_utterances == per_rep.sum()).all()
    assert ((t.ci95_low <= t.keyword_accuracy) & (t.keyword_accuracy <= t.ci95_high)).all()
    d = pd.read_csv(out / "asr_differences.csv")
    assert set(d.condition) == {"theta_int = 90 deg", "theta_int = 73.3 deg", "all scenes"}
    assert ((d.ci95_low <= d.difference) & (d.difference <= d.ci95_high)).all()
    sig = ["dry", "target_image", "input", "rlsfi_1d", "rlsfi_1d_target_image", "rlsfi_2d",
           "rlsfi_2d_target_image"]
    assert asr_signals(METHODS) == sig
    assert list(t.signal) == sig * 2 and list(t.theta_int_deg) == [90.0] * 7 + [73.3] * 7
    assert t[list(ASR_SCORES)].min().min() >= 0 and t[["keyword_accuracy",
                                                        "word_accuracy"]].max().max() <= 1
    # the table is the mean of the per-scene columns over the interferer positions
    np.testing.assert_allclose(t.keyword_accuracy.to_numpy(),
                               asr_table(res.scenes, METHODS).keyword_accuracy.to_numpy())
    s = res.scenes
    assert set(asr_columns(METHODS)) <= set(s.columns)
    for theta in (90.0, 73.3):
        part = s[np.isclose(s.theta_int_deg, theta)]
        got = t[(t.signal == "input") & np.isclose(t.theta_int_deg, theta)]
        assert got.wer.item() == pytest.approx(part.input_wer.mean(), abs=1e-6)


def test_asr_separates_input_and_2d_and_ceilings_bound_the_mixtures(run):
    # Measured (quick run, 8 utterances per signal, mean over the 4 scenes): keyword
    # accuracy input 0.250, RLSFI 1-D 0.141, RLSFI 2-D 0.594; dry 1.0; the target alone
    # 0.938 at the input, 0.688 at the 1-D and 0.938 at the 2-D output.
    res, _, _ = run
    s = res.scenes
    assert (s.dry_word_accuracy >= 0.95).all()
    assert s.rlsfi_2d_keyword_accuracy.mean() >= s.input_keyword_accuracy.mean() + 0.2
    for c, img in (("input", "target_image"), ("rlsfi_1d", "rlsfi_1d_target_image"),
                   ("rlsfi_2d", "rlsfi_2d_target_image")):
        assert (s[f"{img}_word_accuracy"] >= s[f"{c}_word_accuracy"]).all(), c
        # the same for every interferer (within a repetition: the same utterances)
        assert (s.groupby("repetition")[f"{img}_word_accuracy"].nunique() == 1).all()


def test_report_files_and_page_in_chromium(run):
    res, out, base = run
    names = {Path(f).name for f in res.files}
    assert {"asr.csv", "asr.md", "asr.png", "index.html", "clean_target.flac"} <= names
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


def test_scores_do_not_depend_on_the_worker_count(tmp_path):
    sc = load_scenario(_scenario(tmp_path))
    keep = lambda s: _keep(s) and s.theta_int_deg == 90.0  # noqa: E731
    a = run_study(sc, progress=False, cache=Cache(tmp_path / "c"), scene_filter=keep,
                  duration_s=6.0, workers=1)
    b = run_study(sc, progress=False, cache=Cache(tmp_path / "c"), scene_filter=keep,
                  duration_s=6.0, workers=2)
    cols = asr_columns(METHODS)
    assert a.scenes[cols].to_numpy().tobytes() == b.scenes[cols].to_numpy().tobytes()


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
