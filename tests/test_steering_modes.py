"""Every combination of ``study.looks`` (oracle, estimated, both) runs to the end and
writes its whole report, listening page and audio included; a failure in a late step of
the report keeps the files written before it."""

from pathlib import Path

import pandas as pd
import pytest
import yaml

from sim.study import page, report
from sim.study.engine import run_study

ROOT = Path(__file__).resolve().parents[1]


def _scenario(tmp_path, looks) -> Path:
    """The estimated-look study cut to one scene, one short design: seconds."""
    d = yaml.safe_load((ROOT / "scenarios" / "two_speaker_estimated.yaml").read_text())
    d["speech"]["quick_duration_s"] = 1.0
    d["room"].update({"engine": "ism", "t60_s": 0.2, "max_order": 2})
    d["head"]["layout"] = "nao_like"       # no measured data needed
    d["study"].update({"target_azimuths_deg": [90], "interferer_azimuths_deg": [165],
                       "interferer_theta_deg": [90.0], "look_duration_s": 1.0,
                       "look_vote_frame_s": None, "n_sources": "known",
                       "looks": looks})
    d["beamformer"].update({"methods": ["rlsfi_1d"], "fir_length": 256,
                            "grid_step_deg": 10.0})
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


@pytest.mark.parametrize("looks", [["oracle"], ["estimated"], ["oracle", "estimated"],
                                      ["estimated", "oracle"]])
def test_every_steering_combination_writes_its_report(tmp_path, looks):
    out = tmp_path / "out"
    r = run_study(_scenario(tmp_path, looks), quick=True, progress=False,
                  cache=tmp_path / "c", workers=1, out_dir=out)
    folders = [out] if looks == ["oracle"] else [out / m for m in looks]
    for f in folders:
        for name in ("fwsegsnr.csv", "results.csv", "index.html", "run_info.json"):
            assert (f / name).is_file(), f / name
        flac = sorted((f / "audio").glob("*.flac"))
        assert len(flac) == 3, flac            # input, rlsfi_1d, clean target
    if looks != ["oracle"]:
        fw = pd.read_csv(out / "fwsegsnr.csv")
        assert list(dict.fromkeys(fw.look)) == looks
        assert (out / "doa_errors.csv").is_file() and (out / "looks.md").is_file()
        assert "Only estimated looks" in (out / "looks.md").read_text() or \
            "oracle" in looks
    assert all(Path(p).exists() for p in r.files)


def test_estimated_audio_goes_through_the_estimated_designs(tmp_path, monkeypatch):
    """Each mode's excerpts are rendered with that mode's own scenes (its looks)."""
    seen = []
    real = page.listening_audio

    def spy(scenes, methods, inputs, per_scene=()):
        seen.append(tuple(s.look.azimuth_deg[0] for s in scenes))
        return real(scenes, methods, inputs, per_scene)
    monkeypatch.setattr("sim.study.engine.listening_audio", spy)
    run_study(_scenario(tmp_path, ["oracle", "estimated"]), quick=True, progress=False,
              cache=tmp_path / "c", workers=1, out_dir=tmp_path / "out")
    assert len(seen) == 2 and seen[0] == (90.0,)


@pytest.mark.parametrize("looks", [["oracle"], ["estimated"]])
def test_a_failing_page_keeps_the_tables(tmp_path, monkeypatch, looks):
    """The listening page raises: the run fails with one line naming the step and the
    kept files, and the tables and figures are on disk."""
    def broken(*a, **k):
        raise KeyError(("90.0", "rlsfi_1d"))
    monkeypatch.setattr(report, "write_study_page", broken)
    out = tmp_path / "out"
    with pytest.raises(report.ReportStepError, match="listening page") as e:
        run_study(_scenario(tmp_path, looks), quick=True, progress=False,
                  cache=tmp_path / "c", workers=1, out_dir=out)
    assert "\n" not in str(e.value) and "kept" in str(e.value)
    folder = out if looks == ["oracle"] else out / "estimated"
    for name in ("fwsegsnr.csv", "gains.csv", "results.csv", "run_info.json",
                 "fwsegsnr.png"):
        assert (folder / name).is_file(), name
    if looks == ["estimated"]:
        assert (out / "fwsegsnr.csv").is_file() and (out / "doa_errors.csv").is_file()


def test_a_failing_audio_step_keeps_the_tables(tmp_path, monkeypatch):
    """The audio excerpts (made lazily by the page) raise: tables are kept."""
    def broken(*a, **k):
        raise KeyError("look")
    monkeypatch.setattr("sim.study.engine.listening_audio", broken)
    out = tmp_path / "out"
    with pytest.raises(report.ReportStepError, match="listening page"):
        run_study(_scenario(tmp_path, ["oracle"]), quick=True, progress=False,
                  cache=tmp_path / "c", workers=1, out_dir=out)
    assert (out / "fwsegsnr.csv").is_file() and (out / "results.csv").is_file()
