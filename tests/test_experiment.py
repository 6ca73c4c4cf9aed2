"""The two-speaker study: linear shortcut, quick-run regression, golden table, report, CLI.

The quick study (default scenario, ``speech.quick_duration_s`` = 15 s per source, the
full 84-scene grid, fresh cache) runs once per module (about 25-40 s on the 2-core
reference machine, cold cache).
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sim.cache import Cache
from sim.evaluate.designs import design_cached
from sim.evaluate.plan import with_repetitions
from sim.evaluate.scenes import Channel, EvalInputs, SceneSources, Unit, dry_spectra, score_unit
from sim.evaluate.scoring import TargetScorer, effective_response, naive_output, render
from sim.evaluate.tables import summary_table
from sim.head.base import frontmost_mic
from sim.metrics import fwsegsnr, si_sdr
from sim.scenario import load_scenario
from sim.scene import build_head, build_room, simulate_scene
from sim.study import run_study

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "two_speaker.yaml"
KEMAR_SCENARIO = ROOT / "scenarios" / "two_speaker_kemar.yaml"
KEMAR_SOFA = ROOT.parent / "shared" / "data" / "hrtf" / "mit_kemar_normal_pinna.sofa"
GOLDEN = ROOT / "tests" / "golden" / "two_speaker_quick_fwsegsnr.csv"

FWSEGSNR_COLUMNS = [
    "theta_int_deg", "target_azimuth_deg", "input_db", "rlsfi_1d_db", "rlsfi_2d_db",
    "input_std_db", "input_min_db", "input_max_db",
    "rlsfi_1d_std_db", "rlsfi_1d_min_db", "rlsfi_1d_max_db",
    "rlsfi_2d_std_db", "rlsfi_2d_min_db", "rlsfi_2d_max_db",
    "input_si_sdr_db", "rlsfi_1d_si_sdr_db", "rlsfi_2d_si_sdr_db",
]
#: fwsegsnr.csv: the golden columns with the 95 % intervals over the repetitions after
#: the spreads, and the target's DRR / C50 per channel after the other metrics.
CHANNELS = ("input", "rlsfi_1d", "rlsfi_2d")
REPORT_COLUMNS = (FWSEGSNR_COLUMNS[:14]
                  + [f"{c}_ci95_{b}_db" for c in CHANNELS for b in ("low", "high")]
                  + FWSEGSNR_COLUMNS[14:]
                  + [f"{c}_{k}_db" for k in ("drr", "c50") for c in CHANNELS])
#: Repetitions of the quick fixture (the scenario asks for 8; 2 keep the suite short
#: and still give an interval). The golden table is the first repetition's: its seed
#: is the scenario's own (sim.evaluate.plan.repetition_seed).
QUICK_REPETITIONS = 2

#: Margins by which the 2-D output must beat the 1-D output and the input at every
#: (theta_int, target azimuth) of the quick run. Measured (15 s of speech, the EARS
#: rigid-sphere head, designs from its 1.1 m transfer functions): smallest 2-D - 1-D
#: margin +0.93 dB (theta_int 90, target 90; the old nao_like head: +1.67 dB), smallest
#: 2-D - input margin +2.94 dB (nao_like +3.48 dB). The EARS 2-D design rejects the
#: in-plane interferers' direct sound less than nao_like's (band mean -5.4 against
#: -7.3 dB re the look; ring DI 8.1 against 9.3 dB, the 1-D design's 10.0 dB): at head
#: height its lead over the 1-D design is the reverberation only (docs/measurements.md,
#: EARS-head section). The thresholds leave ~0.25 dB / 0.45 dB.
MARGIN_2D_OVER_1D_DB = 0.7
MARGIN_2D_OVER_INPUT_DB = 2.5

#: Golden tolerance, dB (absolute, every column; the file keeps 6 decimals). The chain
#: is deterministic (seeded speech order, seeded room tail, deterministic designs) and
#: free of LAPACK's free choices (the tail's unique square root): re-runs on one
#: machine agree bit for bit, and OpenBLAS's SandyBridge kernel instead of Haswell
#: moves this table by at most 5.3e-6 dB and a per-scene score (which a min/max column
#: can carry) by at most 3.0e-5 dB (the 2-D fwSegSNR; input 2.4e-11 dB), from the
#: rounding of the 2-D design's Gram matrix (tools/compare_kernels.py,
#: docs/measurements.md). .ci/run checks this table under a second kernel. Any real
#: change of a stage (speech material or levels, RIRs, head model, design, FIR, metric)
#: moves at least one of the 238 numbers by far more. The file holds the engine's
#: float32 fwSegSNR analysis (sim.evaluate.scenes.ANALYSIS_DTYPE: float32 spectra,
#: float64 band sums). Regenerated when the band sums became float64 (a float32 sgemm's
#: kernel rounding decided some bands): every number moved by at most 9.0e-5 dB, and
#: the file now lies within 2.5e-5 dB of the faithful float64 analysis (the old one:
#: 8.8e-5 dB); the rounding floor of silent frames (sim.metrics.fwseg.ROUNDING_FLOOR)
#: changes none of its numbers (the table with the floor at 0 is identical).
GOLDEN_ATOL_DB = 5e-5


# ------------------------------------------------------------------------ fixtures
def _quick_scenario():
    """The study scenario with :data:`QUICK_REPETITIONS` repetitions, its talkers fixed
    to slt (target) and rms (interferer): the golden table and the margins below were
    measured, and checked against the study's relations, for that pair. The study's
    voice pool (``speech.voices``) draws other pairs, whose margins differ: with the
    pool this fixture's second repetition is kal16 / slt, and the mean 2-D minus 1-D
    margin over the two repetitions falls to -0.55 dB in a row at theta_int 90
    (docs/measurements.md); the pool's draw is tested in tests/test_speech.py."""
    sc = load_scenario(SCENARIO)
    assert len(sc.speech.voices) >= 4           # the shipped study draws its talkers
    return sc.model_copy(update={
        "study": with_repetitions(sc, QUICK_REPETITIONS).study,
        "speech": sc.speech.model_copy(update={"voices": []})})


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    base = tmp_path_factory.mktemp("study")
    res = run_study(_quick_scenario(), quick=True, out_dir=base / "out",
                    progress=False, cache=Cache(base / "cache"))
    return res, base / "out"


@pytest.fixture(scope="module")
def small_setup(tmp_path_factory):
    """Default head and room, one target + one interferer, one 2-D design, 0.75 s."""
    sc = load_scenario(SCENARIO)
    head = build_head(sc)
    room = build_room(sc, head)
    scene = sc.scenes()[3 * 6 + 6 + 2]          # target 90 deg, raised interferer at 75 deg
    cache = Cache(tmp_path_factory.mktemp("c"))
    t = scene.source("target")
    design = design_cached(head, t.direction, "rlsfi_2d", fs=sc.fs, cache=cache)
    return sc, head, room, scene, design


# --------------------------------------------------------- the linear shortcut
def test_linear_path_equals_naive_12_channel_path(small_setup):
    """sum_n rir_n * h_n applied to the dry signal == 12 convolutions + filter-and-sum."""
    sc, head, room, scene, design = small_setup
    rng = np.random.default_rng(1)
    n = 12000                                     # 0.75 s
    dry = {"target": rng.standard_normal(n), "interferer": rng.standard_normal(n)}
    rirs = {s.name: room.rir(s.position_m) for s in scene.sources}
    naive = naive_output(dry, rirs, design.fir)
    for name in dry:
        fast = render(dry[name], effective_response(rirs[name], design.fir), n)
        err = np.max(np.abs(fast - naive[name])) / np.max(np.abs(naive[name]))
        assert err < 1e-9, (name, err)
    # the input channel too (no beamformer): image at the frontmost microphone
    m0 = frontmost_mic(head)
    mics = naive_output(dry, rirs, None)
    for name in dry:
        fast = render(dry[name], rirs[name][m0], n)
        assert np.max(np.abs(fast - mics[name][m0])) <= 1e-9 * np.max(np.abs(mics[name][m0]))


def test_score_unit_matches_mix_and_metrics(small_setup):
    """score_unit (dry spectra, float32 fwSegSNR analysis) == fwSegSNR / SI-SDR of
    sim.signals.mix's mixture (independent path: 12 images, float64 metrics)."""
    sc, head, room, scene, design = small_setup
    rirs = {s.name: room.rir(s.position_m) for s in scene.sources}
    m = simulate_scene(sc, scene, duration_s=2.0, rirs=rirs)
    from sim.scene import speech_seed
    from sim.signals.speech import speech_signal

    dry = {}
    for s in scene.sources:
        x = speech_signal(s.speech, sc.fs, 2.0, seed=speech_seed(sc, s.name))
        dry[s.name] = x / np.sqrt(np.mean(x ** 2))      # mix(): unit mean power, 0 dB
    n = len(dry["target"])
    m0 = frontmost_mic(head)
    firs = {("look", "rlsfi_2d"): design.fir}
    inputs = EvalInputs(rirs=rirs, firs=firs, dry=dry, n=n, fs=sc.fs,
                        metrics=("fwsegsnr", "si_sdr"), ref_mic=m0, n_mics=head.n_mics,
                        seed=0, spectra=dry_spectra(dry, rirs, design.fir.shape[1]))
    others = tuple((s.name, s.name) for s in scene.sources if s.name != "target")
    got = {}
    for ch in (Channel("input"), Channel("rlsfi_2d", ("look", "rlsfi_2d"))):
        unit = Unit(ch, "target", "target", (SceneSources(0, others),))
        got.update(score_unit(inputs, unit)[0].values)
    ref_in = m.images["target"][m0][:n]
    mix_in = m.mixture[m0][:n]
    # fwSegSNR: float32 analysis, measured within 3e-5 dB here; SI-SDR: float64 sums
    assert got["input_db"] == pytest.approx(fwsegsnr(ref_in, mix_in, sc.fs), abs=1e-4)
    assert got["input_si_sdr_db"] == pytest.approx(si_sdr(ref_in, mix_in), abs=1e-8)
    # beamformer output of the 12-channel mixture, the naive way
    y_t = sum(np.convolve(m.images["target"][k][:n], design.fir[k])[:n] for k in range(12))
    y = sum(np.convolve(m.mixture[k][:n], design.fir[k])[:n] for k in range(12))
    assert got["rlsfi_2d_db"] == pytest.approx(fwsegsnr(y_t, y, sc.fs), abs=1e-4)
    assert got["rlsfi_2d_si_sdr_db"] == pytest.approx(si_sdr(y_t, y), abs=1e-7)


def test_target_scorer_equals_metrics():
    rng = np.random.default_rng(3)
    ref = rng.standard_normal(8000)
    sc = TargetScorer(ref, 16000)
    for k in range(3):
        est = ref * (0.5 + k) + rng.standard_normal(8000) * (0.1 + k) + 0.3
        got = sc.score(est)
        assert got["si_sdr"] == pytest.approx(si_sdr(ref, est), rel=1e-9)
        assert got["fwsegsnr"] == pytest.approx(fwsegsnr(ref, est, 16000), abs=1e-12)


# ---------------------------------------------------------------- the quick study
@pytest.mark.slow
def test_quick_run_2d_beats_1d_and_input(quick):
    res, _ = quick
    s = res.summary()
    assert len(s) == 14 and set(s.theta_int_deg) == {90.0, 73.3}
    m1 = s.rlsfi_2d_db - s.rlsfi_1d_db
    m0 = s.rlsfi_2d_db - s.input_db
    assert (m1 >= MARGIN_2D_OVER_1D_DB).all(), s.assign(margin=m1)[["theta_int_deg",
                                                                      "target_azimuth_deg", "margin"]]
    assert (m0 >= MARGIN_2D_OVER_INPUT_DB).all()
    # and the 1-D design improves on the input on average at both elevations
    for _, part in s.groupby("theta_int_deg"):
        assert (part.rlsfi_1d_db - part.input_db).mean() > 0.3


@pytest.mark.slow
def test_quick_run_scene_table(quick):
    res, _ = quick
    df = res.scenes
    assert len(df) == 84 * QUICK_REPETITIONS
    assert list(df.columns[:4]) == ["repetition", "theta_int_deg", "target_azimuth_deg",
                                    "interferer_azimuth_deg"]
    # the beamformers' reverberation (sim.evaluate.scorer.response_measures): the 1-D
    # output's DRR far below the microphone's (measured -13..-9 dB vs -2..+3 dB: its
    # sidelobes collect the reverberation), the 2-D output's above it (+8..+11 dB)
    assert (df.rlsfi_1d_drr_db < df.input_drr_db - 5).all()
    assert (df.rlsfi_2d_drr_db > df.input_drr_db + 4).all()
    assert (df.rlsfi_2d_c50_db > df.input_c50_db).all()
    for c in ("input_db", "rlsfi_1d_db", "rlsfi_2d_db", "input_si_sdr_db",
              "rlsfi_1d_si_sdr_db", "rlsfi_2d_si_sdr_db"):
        assert np.isfinite(df[c]).all()
    # physical bounds: fwSegSNR is clamped to [-10, 35] per frame; equal power at the
    # source and (almost) equal distances put the input SI-SDR near 0 dB.
    assert df[["input_db", "rlsfi_1d_db", "rlsfi_2d_db"]].stack().between(-10, 35).all()
    assert df.input_si_sdr_db.abs().max() < 6
    assert res.info["n_designs"] == 14 and res.info["n_positions"] == 19
    assert res.info["ref_mic"] == 1      # the EARS head's frontmost: LOCATA's mic 2


@pytest.mark.slow
def test_fwsegsnr_csv_columns_exact(quick):
    _, out = quick
    got = pd.read_csv(out / "fwsegsnr.csv")
    assert list(got.columns) == REPORT_COLUMNS
    assert len(got) == 14
    assert (got.rlsfi_2d_ci95_low_db < got.rlsfi_2d_db).all()
    assert (got.rlsfi_2d_db < got.rlsfi_2d_ci95_high_db).all()
    gains = pd.read_csv(out / "gains.csv")
    assert list(gains.columns[:6]) == ["theta_int_deg", "target_azimuth_deg", "method",
                                       "gain_db", "ci95_low_db", "ci95_high_db"]
    assert len(gains) == 28 and (gains.n_repetitions == QUICK_REPETITIONS).all()
    assert ((gains.ci95_low_db < gains.gain_db) & (gains.gain_db < gains.ci95_high_db)).all()
    assert " ± " in (out / "fwsegsnr.md").read_text()
    for name in ("fwsegsnr.md", "fwsegsnr.png", "design_wng_di.png", "design_wng_di.csv",
                 "results.csv", "results.parquet", "paper_comparison.md"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert len(pd.read_parquet(out / "results.parquet")) == 84 * QUICK_REPETITIONS
    d = pd.read_csv(out / "design_wng_di.csv")
    assert d.freq_hz.min() >= 300 and d.freq_hz.max() <= 5000
    assert {"di_1d_db", "wng_1d_db", "di_2d_db", "wng_2d_db"} <= set(d.columns)
    text = (out / "paper_comparison.md").read_text()
    assert "reproduced" in text and "13.2" in text          # the study's values are there


@pytest.mark.slow
def test_run_info_is_deterministic_and_g_is_not_cached(quick, tmp_path):
    """run_info.json holds nothing that varies between reruns (timings and cache
    statistics are in run_timings.json); the transfer matrices G stay off the disk."""
    import json

    res, out = quick
    info = json.loads((out / "run_info.json").read_text())
    assert set(info) == {"info", "claims"} and "cache" not in info["info"]
    timings = json.loads((out / "run_timings.json").read_text())
    assert set(timings) == {"timings_s", "cache"} and timings["timings_s"]["designs_s"] > 0
    assert set(res.info["cache"]["by_kind"]) == {"design", "rir"}
    # the same run again, from the warm cache, writes the same run_info.json bytes
    again = run_study(_quick_scenario(), quick=True, out_dir=tmp_path, progress=False,
                      cache=Cache(res.info["cache"]["dir"]))
    assert again.info["cache"]["misses"] == 0
    assert (tmp_path / "run_info.json").read_bytes() == (out / "run_info.json").read_bytes()


def _golden_cross_checks(g: pd.DataFrame) -> None:
    """The relations of :func:`test_golden_table`'s docstring, on the table ``g``."""
    assert (g.rlsfi_2d_db - g.rlsfi_1d_db).min() > MARGIN_2D_OVER_1D_DB
    assert (g.rlsfi_2d_db - g.input_db).min() > MARGIN_2D_OVER_INPUT_DB
    assert (g.rlsfi_1d_db - g.input_db).min() > 0.3
    a = g[np.isclose(g.theta_int_deg, 90.0)].set_index("target_azimuth_deg")
    b = g[np.isclose(g.theta_int_deg, 73.3)].set_index("target_azimuth_deg")
    gain_change = {c: float(((b[c] - b.input_db) - (a[c] - a.input_db)).mean())
                   for c in ("rlsfi_1d_db", "rlsfi_2d_db")}
    assert gain_change["rlsfi_1d_db"] < -0.5                # the 1-D gain shrinks ...
    assert abs(gain_change["rlsfi_2d_db"]) < 0.2            # ... the 2-D gain hardly moves
    fw = g[["input_db", "rlsfi_1d_db", "rlsfi_2d_db"]].to_numpy()
    assert fw.min() >= -10 and fw.max() <= 35
    assert g.input_si_sdr_db.abs().max() <= 3.0
    assert 5.0 <= g.input_db.min() and g.input_db.max() <= 8.1
    assert g.input_std_db.max() < 0.5 < g.rlsfi_2d_std_db.min()


@pytest.mark.slow
def test_golden_table(quick):
    """The quick run's fwSegSNR table (full precision) against tests/golden (catches
    silent changes of any stage).

    How the golden values were first checked by other means (they are not just
    "whatever the code printed"):

    * the linear shortcut equals the naive 12-channel computation and the mixture of
      ``sim.signals.mix`` (the two tests above), so the numbers are those of the plain
      definition of the experiment;
    * the study's relations hold: 2-D beats 1-D by more than 0.7 dB and 1-D beats the
      input by more than 0.3 dB at every row (measured smallest margins +0.93 dB and
      +0.75 dB); raising the interferer to theta_int = 73.3 deg shrinks the 1-D gain
      (by 0.82 dB on average, asserted > 0.5 dB) while the 2-D gain hardly moves
      (+0.16 dB, asserted within +-0.2 dB);
    * physical bounds: every value within fwSegSNR's [-10, 35] dB; the input SI-SDR
      within +-3 dB of 0 dB (measured 2.65 dB at most), as for equal-power sources at
      1.0 m and 1.0/1.044 m seen through head shadowing; the input fwSegSNR (measured
      6.81..7.57 dB) within the range the study reports at its input (5.0..8.1 dB); the
      spread over interferer azimuths small at the input (std <= 0.31 dB, asserted
      < 0.5 dB) and larger for the 2-D output (1.77..2.31 dB), whose rejection depends
      on where the interferer falls in the sidelobes.

    The values are those of the default head (the EARS array, ``layout: ears``); the
    old ``nao_like`` head's figures are in docs/measurements.md.

    These cross-checks are asserted on the run itself (before the file is compared or,
    with ``HEADROOM_UPDATE_GOLDEN=1``, written), so the file cannot be regenerated into
    values that break them. Regenerate (after a deliberate change of a stage, and
    re-check the measured values above) with
    ``HEADROOM_UPDATE_GOLDEN=1 python -m pytest tests/test_experiment.py -k golden``.
    """
    res, out = quick
    # fwsegsnr.csv is the summary (over the repetitions) at 4 decimals
    every = res.summary().drop(columns=["n_interferer_positions"])
    np.testing.assert_allclose(pd.read_csv(out / "fwsegsnr.csv").to_numpy(),
                               every[REPORT_COLUMNS].to_numpy(), atol=5e-5 + 1e-9, rtol=0)
    first = res.scenes[res.scenes.repetition == 0]
    got = summary_table(first)[FWSEGSNR_COLUMNS]
    _golden_cross_checks(got)
    if os.environ.get("HEADROOM_UPDATE_GOLDEN"):
        GOLDEN.parent.mkdir(parents=True, exist_ok=True)
        got.to_csv(GOLDEN, index=False, float_format="%.6f")
    want = pd.read_csv(GOLDEN)
    assert list(got.columns) == list(want.columns)
    np.testing.assert_allclose(got.to_numpy(), want.to_numpy(), atol=GOLDEN_ATOL_DB, rtol=0)


@pytest.mark.slow
def test_cached_rerun_is_identical_and_serial_equals_parallel(quick, tmp_path):
    """A second run hits the cache for designs and RIRs and gives identical numbers;
    one worker gives the same numbers as two (subset of the grid, 3 s of speech)."""
    res, _ = quick
    sc = _quick_scenario()            # the fixture's repetitions: their RIRs are cached
    cache_dir = Path(res.info["cache"]["dir"])
    keep = lambda s: s.target_azimuth_deg == 60 and s.interferer_azimuth_deg in (45, 75)
    a = run_study(sc, quick=True, progress=False, cache=Cache(cache_dir), workers=2,
                  scene_filter=keep, duration_s=3.0)
    b = run_study(sc, quick=True, progress=False, cache=Cache(cache_dir), workers=1,
                  scene_filter=keep, duration_s=3.0)
    assert a.info["cache"]["misses"] == 0 and b.info["cache"]["misses"] == 0
    # Not bit for bit: the pool's workers run BLAS single-threaded, the serial path
    # with the default threads, so sums may round differently in the last bits.
    pd.testing.assert_frame_equal(a.scenes, b.scenes, check_exact=False, rtol=1e-12)


# ------------------------------------------------------------------------ KEMAR
@pytest.mark.slow
@pytest.mark.skipif(not KEMAR_SOFA.is_file(),
                    reason=f"measured KEMAR HRTFs not available ({KEMAR_SOFA} missing: the "
                           "shared data folder ../shared is not checked out next to the repo)")
def test_kemar_scenario_end_to_end(tmp_path):
    sc = load_scenario(KEMAR_SCENARIO)
    keep = lambda s: s.target_azimuth_deg in (30, 90) and s.interferer_azimuth_deg == 75
    with warnings.catch_warnings():             # image sources / tail below -40 deg elevation
        warnings.simplefilter("ignore", UserWarning)
        res = run_study(sc, quick=True, out_dir=tmp_path, progress=False,
                        cache=Cache(tmp_path / "cache"), scene_filter=keep, duration_s=3.0)
    assert res.info["n_mics"] == 2 and len(res.scenes) == 4
    df = res.scenes
    assert np.isfinite(df[["input_db", "rlsfi_1d_db", "rlsfi_2d_db"]].to_numpy()).all()
    assert (tmp_path / "fwsegsnr.csv").is_file()
    for d in res.designs.values():
        assert d.fir.shape == (2, 1024)
    # design grids restricted to the measured directions: the horizontal ring is
    # measured, the sphere grid loses its bottom cap
    from beamforming.beamformer import design_grid

    head = build_head(sc)
    assert design_grid("1d", head).n == 72 and 1500 < design_grid("2d", head).n < 2522


# ------------------------------------------------------------------------ CLI
@pytest.mark.slow
def test_cli_bad_scenario_exits_2_before_work(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(SCENARIO.read_text().replace("t60_s: 0.4", "t60_s: -1"))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "sim.run", str(bad), "--out", str(out),
                        "--no-progress", "--cache", str(tmp_path / "c")],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "t60" in p.stderr and "Traceback" not in p.stderr
    assert not out.exists() and not (tmp_path / "c").exists()


def test_fast_di_equals_beamforming_measures(small_setup):
    """The designs' DI (diffuse-field matrix) == beamforming.measures.directivity_index."""
    from beamforming.measures import directivity_index, white_noise_gain

    sc, head, room, scene, design = small_setup
    k = np.arange(1, design.freqs_hz.size, 37)
    f = design.freqs_hz[k]
    want = directivity_index(design.weights[k], head, f, design.look)
    np.testing.assert_allclose(design.di_db[k], want, atol=1e-9)
    np.testing.assert_allclose(design.wng_db[k],
                               white_noise_gain(design.weights[k], head, f, design.look),
                               atol=1e-9)
    assert np.all(design.wng_db[1:] >= -20.0 - 1e-6)       # the WNG constraint holds


def test_cached_design_equals_beamforming_design_beamformer(small_setup, tmp_path):
    """For a head without coverage limits the study's design is exactly
    beamforming.design_beamformer (same grid, desired response, frequencies, FIR)."""
    from beamforming import design_beamformer
    from sim.geometry import Directions

    sc, head, room, scene, _ = small_setup
    look = Directions.from_degrees([120.0], [90.0])
    mine = design_cached(head, look, "rlsfi_1d", fs=sc.fs, cache=Cache(tmp_path))
    des, fir = design_beamformer(head, look, "1d", wng_db=-20.0, beamwidth_deg=20.0,
                                 fs=sc.fs, length=1024)
    np.testing.assert_allclose(mine.weights, des.weights, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mine.fir, fir, rtol=0, atol=1e-12)


def test_wng_sentence_is_computed_from_the_data():
    """The report's WNG sentence says what the design table shows, either way."""
    from sim.study.report import _wng_sentence

    f = np.arange(300.0, 5001.0, 15.625)
    table = pd.DataFrame({"freq_hz": f, "wng_1d_db": np.full(f.size, -20.0),
                          "wng_2d_db": np.linspace(-20.0, -5.0, f.size)})
    params = {"rlsfi_1d": {"wng_db": -20.0}, "rlsfi_2d": {"wng_db": -20.0}}
    assert _wng_sentence(table, params) == (
        "WNG: both designs meet the -20 dB bound at every frequency (lowest WNG over the "
        "band: 1-D -20.00 dB, 2-D -20.00 dB).")
    table.loc[5, "wng_2d_db"] = -20.5
    text = _wng_sentence(table, params)
    assert f"2-D falls below its -20 dB bound at 1 of {f.size} frequencies" in text
    assert "both designs meet" not in text and "2-D -20.50 dB" in text
