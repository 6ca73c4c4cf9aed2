"""The one evaluation path: the batch scores a scene as the study does, with what the
study can score (sensor self-noise, microphone mismatch, a per-scene LCMV), and the
study's units give the same numbers however finely they are split or run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from sim import batch
from sim.evaluate.plan import column
from sim.evaluate.scenes import Channel, plan_units
from sim.mix import write_wav
from sim.scenario import parse_scenario
from sim.speech import speech_signal
from sim.study.engine import run_study

ROOT = Path(__file__).resolve().parents[1]
FS = 16000
DURATION_S = 2.0
METHODS = ["rlsfi_1d", "lcmv"]


def _voices(tmp: Path) -> dict:
    """One utterance file per voice: a speech spec whose signal does not depend on the
    seed (the study and the batch draw their utterance orders from different seeds)."""
    out = {}
    for role, voice in (("target", "slt"), ("interferer", "rms")):
        x = speech_signal(f"builtin:{voice}", FS, DURATION_S, seed=3)
        (tmp / voice).mkdir()
        write_wav(tmp / voice / "utterance.wav", x, FS)
        out[role] = str(tmp / voice)
    return out


def _common(voices: dict) -> dict:
    return {
        "fs": FS, "seed": 11,
        "room": {"dimensions_m": [6.0, 5.0, 3.0], "t60_s": 0.4, "mode": "ism",
                 "max_order": 1, "air_absorption": False},
        "head": {"model": "sphere", "radius_m": 0.0875, "position_m": [3.0, 2.5, 1.5],
                 "self_noise_snr_db": 25.0,
                 "mismatch": {"gain_db_std": 0.5, "phase_deg_std": 2.0}},
        "speech": {**voices, "duration_s": DURATION_S, "quick_duration_s": DURATION_S},
        "beamformer": {"methods": METHODS, "wng_db": -20.0, "fir_length": 256,
                       "grid_step_deg": 10.0},
        "metrics": ["fwsegsnr", "si_sdr"]}


def _study(voices: dict):
    d = {"name": "one_scene", **_common(voices),
         "study": {"target_azimuths_deg": [60.0], "target_theta_deg": 90.0,
                   "target_distance_m": 1.0, "interferer_azimuths_deg": [105.0],
                   "interferer_theta_deg": [90.0], "interferer_horizontal_distance_m": 1.0,
                   "target_level_db": 0.0, "interferer_level_db": 0.0}}
    return parse_scenario(d, base_dir=ROOT / "scenarios")


def _montecarlo(voices: dict) -> dict:
    """Trial 0 of this batch is the study's one scene: every distribution a value."""
    return {"name": "one_trial", **_common(voices),
            "montecarlo": {
                "trials": 1, "duration_s": DURATION_S, "look_step_deg": 5.0,
                "target": {"azimuth_deg": 60.0, "theta_deg": 90.0, "distance_m": 1.0,
                           "level_db": 0.0},
                "interferers": {"count": 1, "azimuth_deg": 105.0, "theta_deg": 90.0,
                                "distance_m": 1.0, "level_db": 0.0},
                "room": {"dimensions_m": [6.0, 5.0, 3.0], "t60_s": 0.4,
                         "head_position_frac": [0.5, 0.5, 0.5]}}}


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("evaluate")
    voices = _voices(tmp)
    cache = tmp / "cache"
    study = run_study(_study(voices), quick=True, progress=False, cache=cache, workers=1)
    mc = tmp / "one_trial.yaml"
    mc.write_text(yaml.safe_dump(_montecarlo(voices)))
    out = tmp / "batch"
    # the command line, with self-noise, mismatch and lcmv set
    assert batch.main([str(mc), "--out", str(out), "--workers", "1", "--no-progress",
                       "--cache", str(cache)]) == 0
    with batch.ResultStore(out / batch.STORE_NAME) as st:
        rows = st.rows()
    return study, rows


def test_batch_gives_the_study_numbers_for_the_same_scene(scenes):
    study, rows = scenes
    assert len(rows) == 1 and len(study.scenes) == 1
    got, want = rows[0]["metrics"], study.scenes.iloc[0]
    cols = [column(c, m) for c in ["input", *METHODS] for m in ("fwsegsnr", "si_sdr")]
    assert sorted(got) == sorted(cols)
    for c in cols:
        # the same RIRs, speech, noise and designs: equal to float round-off
        assert got[c] == pytest.approx(float(want[c]), abs=1e-9), c
    # the scene is not trivial: the beamformers change the scores, the LCMV most
    assert got["lcmv_db"] != pytest.approx(got["input_db"], abs=0.1)


def test_units_split_finely_give_the_same_scores(tmp_path):
    """Splitting the target groups into units of one scene and running them on two
    local processes changes nothing: each unit renders and scores its scenes alone."""
    from sim.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "two_speaker_anechoic.yaml")
    st = sc.study.model_copy(update={"target_azimuths_deg": [60.0, 90.0],
                                     "interferer_azimuths_deg": [15.0, 105.0, 165.0],
                                     "interferer_theta_deg": [90.0]})
    sc = sc.model_copy(update={"study": st, "speech": sc.speech.model_copy(
        update={"quick_duration_s": 2.0})})
    one = run_study(sc, quick=True, progress=False, cache=tmp_path, workers=1)
    two = run_study(sc, quick=True, progress=False, cache=tmp_path, workers=2)
    num = one.scenes.select_dtypes("number").columns
    np.testing.assert_array_equal(one.scenes[num].to_numpy(), two.scenes[num].to_numpy())
    units = plan_units(one.plan.scenes, one.plan.methods, [], workers=2)
    # 2 targets x 3 channels, split until there are 16 units per worker or a scene each
    assert len(units) == 2 * 3 * 3 and all(len(u.scenes) == 1 for u in units)
    # heaviest first; the reference microphone's units render nothing of their own
    costs = [u.cost for u in units]
    assert costs == sorted(costs, reverse=True)
    assert {u.cost for u in units if u.channel == Channel("input")} == {2}
