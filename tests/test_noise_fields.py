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


def _nodding(noise) -> dict:
    d = yaml.safe_load((ROOT / "scenarios" / "nodding_head.yaml").read_text())
    d["speech"]["quick_duration_s"] = 1.5
    d["study"].update(target_azimuths_deg=[90], interferer_azimuths_deg=[45],
                      interferer_theta_deg=[90.0])
    d["beamformer"]["methods"] = ["rlsfi_2d"]
    if noise is not None:
        d["noise"] = [{"name": "babble", "kind": "babble", "level_db": noise}]
    return d


@pytest.mark.slow
def test_motion_study_scores_the_noise_field():
    from sim.cache import Cache
    from sim.study.motion import run_motion_study

    res = {}
    for tag, noise in (("loud", 0.0), ("none", None)):
        sc = parse_scenario(_nodding(noise), base_dir=ROOT / "scenarios")
        res[tag] = run_motion_study(sc, quick=True, progress=False,
                                    cache=Cache(enabled=False)).scenes
    loud, none = res["loud"].set_index("steering"), res["none"].set_index("steering")
    assert list(loud.index) == list(none.index) == ["bank", "fixed", "static"]
    cols = ["input_db", "rlsfi_2d_db", "input_si_sdr_db", "rlsfi_2d_si_sdr_db"]
    # a field as loud as the target: every score of every steering falls
    assert (loud[cols].to_numpy() < none[cols].to_numpy() - 0.5).all()


def test_moving_scene_render_holds_the_field(head):
    from sim.scene.moving import simulate_moving_scene

    sc = parse_scenario(_nodding(-10.0), base_dir=ROOT / "scenarios")
    sc = sc.model_copy(update={"room": sc.room.model_copy(update={"engine": "anechoic"})})
    mix, _ = simulate_moving_scene(sc, sc.scene(0), duration_s=1.0)
    assert mix.roles["babble"] == "noise"
    ratio = np.mean(mix.images["babble"] ** 2) / np.mean(mix.images["target"] ** 2)
    assert 10 * np.log10(ratio) == pytest.approx(-10.0, abs=1e-9)
    assert np.allclose(mix.mixture, sum(mix.images.values()))


def _fake_detect(seen):
    from sim.geometry import Directions
    from sim.localize.selection import Detected

    def detect(x, fs, head, method, grid, vote_frame_s=None, n_sources=None):
        seen.append(np.array(x))
        return Detected(Directions.from_degrees([90.0], [90.0]), np.ones(1))
    return detect


def test_estimated_looks_hear_the_noise_field(head, monkeypatch):
    """The mixture (and the wake segment) the robot localises from holds the scored
    scene's own noise field, at its level re the target image."""
    import dataclasses

    from sim.evaluate import looks

    d = _three()
    d["study"]["looks"] = ["oracle", "estimated"]
    d["study"]["target_azimuths_deg"] = [90]
    sc = parse_scenario(d, base_dir=THREE.parent)
    assert sc.noise and "estimated" in sc.study.looks       # loads now
    plan = study_plan(sc, quick=True)
    n = 16000 * 2
    rng = np.random.default_rng(1)
    dry = {name: rng.standard_normal(n) for name in plan.speech}
    rir = np.zeros((head.n_mics, 64))
    rir[:, 3] = 0.5
    rirs = {k: rir for s in plan.scenes for k in
            (s.target_position, *[p for _, p in s.interferers])}
    got = {}
    for tag, p in (("with", plan), ("without", dataclasses.replace(plan, noise_fields=()))):
        seen = []
        monkeypatch.setattr(looks, "detect_sources", _fake_detect(seen))
        looks.estimated_looks(p, head, rirs, dry, sc.study, 10.0)
        got[tag] = seen                 # per scene: the mixture, then the wake segment
    field = plan_field(head, plan, n)
    scales = field_scales(plan, dry, rirs, n)
    m = min(n, int(round(sc.study.look_duration_s * plan.fs)))
    k = int(round(sc.study.wake_s * plan.fs))
    for j, s in enumerate(plan.scenes):
        mix_f = got["with"][2 * j] - got["without"][2 * j]
        wake_f = got["with"][2 * j + 1] - got["without"][2 * j + 1]
        assert np.allclose(mix_f, scales[s.index] * field[:, :m], atol=1e-12)
        assert np.allclose(wake_f, scales[s.index] * field[:, n - k:], atol=1e-12)
        # -10 dB re the target's image (0.5 * dry) at the microphones, over the mixture
        ratio = np.mean(mix_f ** 2) / np.mean((0.5 * dry["target"][:m]) ** 2)
        assert 10 * np.log10(ratio) == pytest.approx(-10.0, abs=0.5)


@pytest.mark.slow
def test_robustness_sweep_scores_the_noise_field():
    from sim.robustness.tasks import level_task
    from sim.scenario import RobustnessConfig

    base = yaml.safe_load((ROOT / "scenarios" / "two_speaker_anechoic.yaml").read_text())
    base["study"].update(target_azimuths_deg=[90.0], interferer_azimuths_deg=[45.0],
                         interferer_theta_deg=[90.0])
    base["speech"]["quick_duration_s"] = 3.0
    cfg = RobustnessConfig(wng_db=[-20.0], methods=["mvdr_superdirective"], draws=1,
                           levels=[{"name": "nominal"}])
    rows = {}
    for tag, noise in (("loud", 0.0), ("none", None)):
        d = yaml.safe_load(yaml.safe_dump(base))
        if noise is not None:
            d["noise"] = [{"name": "babble", "kind": "babble", "level_db": noise}]
        d["robustness"] = {"wng_db": [-20.0], "methods": ["mvdr_superdirective"],
                           "levels": [{"name": "nominal"}]}
        sc = parse_scenario(d, base_dir=ROOT / "scenarios")
        rows[tag] = level_task(sc, cfg, 0, 0, quick=True)[0]
    # a field as loud as the target at the head lowers the scores; the design (nominal
    # head, its DI) is unchanged
    assert rows["loud"]["input_db"] < rows["none"]["input_db"] - 2.0
    assert rows["loud"]["output_db"] < rows["none"]["output_db"] - 1.0
    assert rows["loud"]["di_design_db"] == pytest.approx(rows["none"]["di_design_db"])
