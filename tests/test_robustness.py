"""The robustness sweep: nominal level unperturbed, perturbations cost directivity (more
at a low WNG bound), deterministic, validated configuration."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from manifest_check import assert_same_signal, check_tiling, rebuilt_dry
from pydantic import ValidationError

from sim.evaluate.plan import dry_signals, study_plan
from sim.robustness import RobustnessConfig, run_robustness
from sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def small():
    sc = load_scenario(ROOT / "scenarios" / "two_speaker_anechoic.yaml")
    study = sc.study.model_copy(update={"target_azimuths_deg": [90.0],
                                        "interferer_azimuths_deg": [45.0],
                                        "interferer_theta_deg": [90.0]})
    speech = sc.speech.model_copy(update={"quick_duration_s": 4.0})
    sc = sc.model_copy(update={"study": study, "speech": speech})
    cfg = RobustnessConfig(wng_db=[-20.0, 0.0], methods=["mvdr_superdirective"], draws=1,
                           levels=[{"name": "nominal"},
                                   {"name": "bad", "gain_db_std": 1.0, "phase_deg_std": 5.0,
                                    "position_std_m": 0.002, "doa_error_deg": 3.0,
                                    "self_noise_snr_db": 30.0}])
    return sc, cfg


def test_sweep_rows_report_and_trade_off(small, tmp_path):
    sc, cfg = small
    df = run_robustness(sc, cfg, tmp_path, workers=0, progress=False)
    assert len(df) == 2 * 2
    nom, bad = df[df.level == "nominal"], df[df.level == "bad"]
    # nothing perturbed: the true DI is the design DI
    np.testing.assert_allclose(nom.di_true_db, nom.di_design_db, rtol=1e-12)
    # perturbed: the array loses directivity, more so at the low bound (measured:
    # -20 dB bound 10.98 -> 9.28 dB, 0 dB bound 10.81 -> 10.67 dB; gain at -20 dB
    # 5.89 -> -2.11 dB)
    drop = (bad.di_design_db - bad.di_true_db).to_numpy()
    assert drop[0] > 1.0 and 0 < drop[1] < drop[0] / 3
    # and the low bound's fwSegSNR gain collapses under the perturbation
    assert bad.gain_db.iloc[0] < nom.gain_db.iloc[0] - 5
    for f in ("robustness.csv", "robustness_summary.csv", "robustness.md",
              "robustness_gain.png", "robustness_di.png", "robustness_best.json"):
        assert (tmp_path / f).stat().st_size > 0
    md = (tmp_path / "robustness.md").read_text()
    assert "| bad | " in md
    # speech_manifest.csv: what every unit spoke (the scenario's own voices: the sweep
    # renders each role's spec, not the pool's draw), the utterances where it says
    m = pd.read_csv(tmp_path / "speech_manifest.csv")
    check_tiling(m, 4.0)
    assert set(m.repetition) == {0}
    assert dict(zip(m.role, m.voice)) == {"target": sc.speech.target,
                                           "interferer": sc.speech.interferer}
    plan = study_plan(sc, quick=True)
    dry = dry_signals(plan)
    for name, rows in m.groupby("source"):
        assert_same_signal(rebuilt_dry(rows, plan.fs), dry[name])
    again = run_robustness(sc, cfg, None, workers=0, progress=False)
    pd.testing.assert_frame_equal(df, again)


@pytest.mark.parametrize("bad, match", [
    ({"methods": ["das"]}, "no WNG bound to sweep"),
    ({"wng_db": [-80.0]}, "-60..20 dB"),
    ({"levels": [{"name": "a"}, {"name": "a"}]}, "distinct"),
    ({"levels": [{"name": "a", "position_std_m": 0.5}]}, "position_std_m"),
    ({"levels": [{"name": "a", "speed": 1}]}, "speed"),
])
def test_config_refuses(bad, match):
    base = {"wng_db": [-10.0], "levels": [{"name": "nominal"}]}
    with pytest.raises(ValidationError, match=match):
        RobustnessConfig(**{**base, **bad})


def test_cli_errors_are_one_line_exit_2(tmp_path, capsys):
    from sim.robustness.__main__ import main

    assert main([str(tmp_path / "nope.yaml"), "--out", str(tmp_path)]) == 2
    assert main([str(ROOT / "scenarios" / "two_speaker.yaml"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "cannot read scenario file" in err[0] and "'robustness'" in err[1]


def test_interrupted_sweep_resumes_every_unit_exactly_once(small, tmp_path):
    """Ctrl-C after the first committed unit keeps it in the store; --resume runs only
    the other one; every unit is stored once and the rows equal an uninterrupted run."""
    import sqlite3

    from sim.batch.store import STORE_NAME

    sc, cfg = small
    seen = []

    def interrupt(unit, rows):
        seen.append(unit)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_robustness(sc, cfg, tmp_path, workers=0, progress=False, on_stored=interrupt)
    assert seen == [0]
    with pytest.raises(ValueError, match="--resume"):       # a store with units: refused
        run_robustness(sc, cfg, tmp_path, workers=0, progress=False)
    ran = []
    df = run_robustness(sc, cfg, tmp_path, workers=0, progress=False, resume=True,
                        on_stored=lambda unit, rows: ran.append(unit))
    assert ran == [1]
    con = sqlite3.connect(tmp_path / STORE_NAME)
    total, distinct = con.execute("SELECT COUNT(*), COUNT(DISTINCT trial) FROM trials").fetchone()
    con.close()
    assert total == distinct == 2
    pd.testing.assert_frame_equal(df, run_robustness(sc, cfg, None, workers=0, progress=False))
    # a different sweep into the same store is refused, not mixed in
    other = cfg.model_copy(update={"wng_db": [-10.0]})
    with pytest.raises(ValueError, match="different scenario"):
        run_robustness(sc, other, tmp_path, workers=0, progress=False, resume=True)
