"""Scenes beyond the paper's grid: diffuse noise fields (``noise:``), fixed extra talkers
beside a study grid, and the three-talker scenario end to end."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import soundfile as sf
import yaml

from sim.evaluate.noise_fields import field_scales, plan_field
from sim.evaluate.plan import study_plan
from sim.head import default_head
from sim.room.diffuse_field import field_mixing
from sim.room.tail import diffuse_cross_spectra, tail_directions
from sim.scenario import ScenarioError, load_scenario, parse_scenario
from sim.signals.diffuse import FIELD_NFFT, babble_streams, coherence, mix_diffuse

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "scenarios" / "three_talkers_diffuse.yaml"


def _three() -> dict:
    return yaml.safe_load(THREE.read_text())


@pytest.fixture(scope="module")
def head():
    return default_head()


# --- the scenario keys ------------------------------------------------------------
@pytest.mark.parametrize("edit, where", [
    (lambda d: d["noise"][0].update(levl_db=-3.0), "noise[0].levl_db"),
    (lambda d: d["noise"][0].update(kind="pink"), "noise[0].kind"),
    (lambda d: d["noise"][0].update(kind="file"), "noise[0].path"),
    (lambda d: d["noise"][0].update(talkers=0), "noise[0].talkers"),
    (lambda d: d["noise"][0].update(name="talker3"), "noise[0].name"),
    (lambda d: d["noise"][0].update(level_db=float("nan")), "noise[0].level_db"),
    (lambda d: d["sources"][0].update(role="target"), "sources[0].role"),
    (lambda d: d["sources"][0].update(name="target"), "sources[0].name"),
])
def test_bad_keys_refused_in_one_line(edit, where):
    d = _three()
    edit(d)
    with pytest.raises(ScenarioError) as e:
        parse_scenario(d, base_dir=THREE.parent)
    msg = str(e.value)
    assert where in msg, msg
    assert len(msg.strip().splitlines()) == 1, msg


def test_missing_noise_file_refused(tmp_path):
    d = _three()
    d["noise"][0] = {"name": "hum", "kind": "file", "level_db": -5.0, "path": "nope.wav"}
    with pytest.raises(ScenarioError, match=r"noise\[0\]\.path.*no such audio file"):
        parse_scenario(d, base_dir=tmp_path)


def test_three_talkers_plan():
    sc = load_scenario(THREE)
    plan = study_plan(sc, quick=True)
    assert len(plan.scenes) == 6
    for s in plan.scenes:               # grid interferer + the fixed third talker
        assert [n for n, _ in s.interferers] == ["interferer", "talker3"]
        assert s.null_directions_deg[1] == pytest.approx((250.0, 90.0))
        assert s.null_directions_deg[0] == pytest.approx(
            (s.interferer_azimuth_deg, s.theta_int_deg))
    assert [f.name for f in plan.noise_fields] == ["babble"]
    assert plan.roles == {"target": "target", "interferer": "interferer",
                          "talker3": "interferer"}


# --- the diffuse field against the model -----------------------------------------
def _model_coherence(head, fs):
    f = np.arange(FIELD_NFFT // 2 + 1) * fs / FIELD_NFFT
    f[0] = f[1] * 1e-3
    C = diffuse_cross_spectra(head, f, tail_directions(1024), 5.0)
    d = np.sqrt(np.real(np.einsum("fnn->fn", C)))
    return C, C / (d[:, :, None] * d[:, None, :])


@pytest.mark.parametrize("kind", ["white", "babble"])
def test_field_coherence_matches_the_head_model(head, kind):
    fs, n = 16000, 16000 * 8
    L = field_mixing(head, fs)
    if kind == "white":
        x = np.random.default_rng(3).standard_normal((head.n_mics, n))
    else:
        x = babble_streams(head.n_mics, n, fs, ("builtin:slt", "builtin:rms"), 4, seed=3)
    y = mix_diffuse(L, x)
    _, coh = coherence(y)
    C, model = _model_coherence(head, fs)
    off = ~np.eye(head.n_mics, dtype=bool)
    low = slice(8, 48)          # 250 .. 1500 Hz: the head's pairs are clearly coherent
    err = np.abs(coh[low] - model[low])[:, off]
    # measured (8 s, ~500 Welch frames): median 0.025 (white) / 0.041 (babble), 95 %
    # 0.065 / 0.13; the independent streams are 0.58 away (the model's median |coh| 0.58)
    assert np.median(err) < 0.06
    assert np.percentile(err, 95) < 0.2
    assert np.median(np.abs(model[low])[:, off]) > 0.4          # not a trivial match
    _, coh0 = coherence(x)
    assert np.median(np.abs(coh0[low] - model[low])[:, off]) > 0.4
    band = slice(8, 240)        # up to 7.5 kHz, where the model is near 0 (estimation floor)
    assert np.percentile(np.abs(coh[band] - model[band])[:, off], 95) < 0.2
    if kind == "white":   # power per mic and frequency follows diag C (white streams)
        G, _ = coherence(y)
        p = np.real(np.einsum("fnn->fn", G[band]))
        ratio = p / np.real(np.einsum("fnn->fn", C[band]))
        assert np.std(10 * np.log10(ratio / ratio.mean())) < 0.6    # dB


def test_field_level_re_target(head):
    sc = load_scenario(THREE)
    plan = study_plan(sc, quick=True)
    n = 16000 * 2
    field = plan_field(head, plan, n)
    # the babble at level -10 dB: mean power over the microphones 0.1 (unscaled)
    assert np.mean(field ** 2) == pytest.approx(10 ** (-10 / 10), rel=1e-9)
    rng = np.random.default_rng(0)
    dry = {"target": rng.standard_normal(n)}
    rir = np.zeros((head.n_mics, 64))
    rir[:, 3] = 0.5
    rirs = {s.target_position: rir for s in plan.scenes}
    scales = field_scales(plan, dry, rirs, n)
    want = 0.25 * np.sum(dry["target"][:n - 3] ** 2) / n   # the image's first n samples
    for s in plan.scenes:
        assert scales[s.index] ** 2 == pytest.approx(want, rel=1e-9)


# --- end to end ---------------------------------------------------------------------
def _run(args, cwd):
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_three_talkers_study_end_to_end(tmp_path):
    d = _three()
    d["speech"]["quick_duration_s"] = 3.0
    d["study"]["target_azimuths_deg"] = [90]
    out = {}
    for tag, level in (("loud", 0.0), ("quiet", -40.0), ("none", None)):
        e = yaml.safe_load(yaml.safe_dump(d))
        if level is None:
            e.pop("noise")
        else:
            e["noise"][0]["level_db"] = level
        path = tmp_path / f"{tag}.yaml"
        path.write_text(yaml.safe_dump(e))
        r = _run(["sim.run", str(path), "--quick", "--out", str(tmp_path / tag),
                  "--no-progress", "--cache", "off", "--workers", "1"], tmp_path)
        assert r.returncode == 0, r.stderr[-2000:]
        out[tag] = pd.read_csv(tmp_path / tag / "results.csv")
    assert len(out["loud"]) == 2
    cols = ["input_db", "rlsfi_2d_db", "lcmv_si_sdr_db", "input_si_sdr_db"]
    # a field as loud as the target lowers every score; at -40 dB it changes little
    assert (out["loud"][cols].to_numpy() < out["none"][cols].to_numpy() - 0.5).all()
    assert np.abs(out["quiet"][cols].to_numpy() - out["none"][cols].to_numpy()).max() < 0.3
    # the listening excerpts carry the field too
    a, _ = sf.read(next((tmp_path / "loud" / "audio").glob("*_input.flac")))
    b, _ = sf.read(next((tmp_path / "none" / "audio").glob("*_input.flac")))
    assert not np.allclose(a, b)


@pytest.mark.slow
def test_montecarlo_batch_carries_a_noise_field(tmp_path):
    d = yaml.safe_load((ROOT / "scenarios" / "montecarlo.yaml").read_text())
    d["montecarlo"]["trials"] = 2
    d["montecarlo"]["duration_s"] = 2.0
    d["montecarlo"]["interferers"]["count"] = 2          # three talkers per trial
    out = {}
    for tag, noise in (("with", [{"name": "babble", "kind": "babble", "level_db": 0.0}]),
                       ("without", [])):
        p = tmp_path / f"{tag}.yaml"
        p.write_text(yaml.safe_dump(dict(d, noise=noise)))
        r = _run(["sim.batch", str(p), "--out", str(tmp_path / tag), "--workers", "1",
                  "--no-progress", "--cache", str(tmp_path / "cache")], tmp_path)
        assert r.returncode == 0, r.stderr[-2000:]
        out[tag] = pd.read_csv(tmp_path / tag / "trials.csv").sort_values("trial")
    # the same draws (the field draws from its own seed), every score lower with the field
    assert (out["with"]["target_azimuth_deg"].to_numpy()
            == out["without"]["target_azimuth_deg"].to_numpy()).all()
    assert (out["with"]["n_interferers"] == 2).all()
    cols = ["input_db", "input_si_sdr_db", "rlsfi_2d_db", "rlsfi_2d_si_sdr_db"]
    assert (out["with"][cols].to_numpy() < out["without"][cols].to_numpy() - 0.5).all()


def test_rendered_scene_holds_the_field(head):
    from sim.scene import simulate_scene
    sc = load_scenario(THREE)
    mix = simulate_scene(sc, 0, duration_s=1.0, head=head)
    assert mix.roles["babble"] == "noise" and mix.roles["talker3"] == "interferer"
    ratio = np.mean(mix.images["babble"] ** 2) / np.mean(mix.images["target"] ** 2)
    assert 10 * np.log10(ratio) == pytest.approx(-10.0, abs=1e-9)
    assert np.allclose(mix.mixture, sum(mix.images.values()))
    assert np.allclose(mix.interference, mix.images["interferer"] + mix.images["talker3"]
                       + mix.images["babble"])


@pytest.mark.slow
def test_localise_three_talkers_in_babble(tmp_path):
    r = _run(["sim.localize", "scenes", str(THREE), "--out", str(tmp_path), "--scene", "0",
              "--duration", "2", "--method", "srp_phat"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    t = pd.read_csv(tmp_path / "doa_scenes.csv")
    errs = [f"mixture_{n}_error_deg" for n in ("target", "interferer", "talker3")]
    assert list(t[errs].columns) == errs and np.isfinite(t[errs].to_numpy()).all()


@pytest.mark.parametrize("key", ["motion", "robustness", "study.looks"])
def test_noise_refused_where_it_is_not_rendered(key):
    d = _three()
    if key == "study.looks":
        d["study"]["looks"] = ["oracle", "estimated"]
    elif key == "robustness":
        d["robustness"] = {"wng_db": [-20], "levels": [{"name": "nominal"}]}
    else:
        d["motion"] = {"head": {"pitch_deg": {"amplitude_deg": 20.0, "period_s": 2.5}}}
    with pytest.raises(ScenarioError) as e:
        parse_scenario(d, base_dir=THREE.parent)
    msg = str(e.value)
    assert "noise: diffuse noise fields are not rendered" in msg and key in msg, msg
