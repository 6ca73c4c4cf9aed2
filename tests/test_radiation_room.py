"""Frequency-dependent source directivity applied in the room (sim.room + sim.radiation)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import sofar

from sim.geometry import fibonacci_grid
from sim.head import FreeFieldArray
from sim.radiation.cap import SphericalCap, cap_preset
from sim.radiation.measured import MeasuredPattern
from sim.radiation.source import RadiatingSource
from sim.room import HeadRoom, SourceDirectivity
from sim.room.early import band_filters

FS = 16000
HEAD = np.array([3.05, 2.45, 1.2])
SRC = HEAD + np.array([0.31, 0.95, 0.05])
GOLDEN = Path(__file__).parent / "golden" / "first_order_rirs.npz"
TWO_MICS = np.array([[-0.05, 0, 0], [0.05, 0.02, 0.01]])


def _spec(h, n=8192):
    return np.fft.rfft(h, n=n, axis=-1)


#: Largest difference from the golden RIRs, relative to their peak. Measured: 2e-17 ..
#: 3e-16 between OpenBLAS's Haswell and SandyBridge kernels on one machine, 1.1e-14
#: between two machines; the chain (pra's C++ image sources, FFTs, the
#: tail's matrix products) is floating point, so not bit for bit.
FIRST_ORDER_RTOL = 1e-13


def test_first_order_patterns_match_the_golden_rirs():
    """The first-order patterns (and omni) give the RIRs of tests/golden/first_order_rirs.npz.

    The file was first written by the code before the frequency-dependent path existed
    (so that path provably left the first-order patterns alone); its values are checked
    against physics in tests/test_directivity.py. It was rewritten once when the diffuse
    tail's mixing became the unique Hermitian square root (the first 128
    samples, before the tail starts, were bit-identical to the old file's). Regenerate
    after a deliberate change with ``HEADROOM_UPDATE_GOLDEN=1 python -m pytest
    tests/test_radiation_room.py -k golden``.
    """
    room = HeadRoom(FreeFieldArray(TWO_MICS), t60=0.4, head_position=HEAD, engine="hybrid",
                    seed=11, rir_length_s=0.12)
    got = {"omni": room.rir(SRC)}
    for p, f in (("subcardioid", (0.2, -0.7, 0.4)), ("cardioid", (-0.3, -0.9, -0.6)),
                 ("hypercardioid", (1.0, 0.2, 0.0))):
        got[p] = room.rir(SRC, directivity=SourceDirectivity(p, f))
    if os.environ.get("HEADROOM_UPDATE_GOLDEN"):
        np.savez(GOLDEN, **got)
    gold = np.load(GOLDEN)
    assert sorted(gold.files) == sorted(got)
    for p, h in got.items():
        g = gold[p]
        assert h.shape == g.shape, p
        np.testing.assert_allclose(h, g, rtol=0, atol=FIRST_ORDER_RTOL * np.abs(g).max(),
                                   err_msg=p)


def test_anechoic_direct_path_gets_the_pattern():
    """Anechoic: facing the head the loudspeaker equals the omni source (on-axis
    response 1); facing elsewhere the RIR's spectrum is the omni's times D(f, angle)
    below 0.9 fs/2."""
    room = HeadRoom(FreeFieldArray(TWO_MICS), dimensions=(6.0, 5.0, 3.0), head_position=HEAD,
                    engine="anechoic")
    cap = cap_preset("loudspeaker")
    h = room.rir(SRC)
    on = room.rir(SRC, directivity=RadiatingSource.towards(cap, SRC, HEAD))
    np.testing.assert_allclose(on, h, rtol=0, atol=1e-12 * np.abs(h).max())
    facing = (1.0, 0.0, 0.0)
    hd = room.rir(SRC, directivity=RadiatingSource(cap, facing))
    f = np.fft.rfftfreq(8192, 1 / FS)
    band = (f > 50) & (f < 0.85 * FS / 2)
    e = (HEAD - SRC) / np.linalg.norm(HEAD - SRC)
    D = cap.pattern(f[band], [e @ np.asarray(facing)])[:, 0]
    ratio = _spec(hd)[:, band] / _spec(h)[:, band]
    err = np.abs(ratio - D[None]).max()
    assert err < 5e-4, err                     # measured 8e-5
    assert np.abs(D).min() < 0.6               # a real effect (|D| at 3.4 kHz: 0.5)


def test_reflection_gets_the_unmirrored_pattern():
    """One floor reflection: the image's emission direction, un-mirrored (z flipped),
    selects the pattern value; the mirrored (wrong) angle differs."""
    absorption = {w: 1.0 for w in ("west", "east", "south", "north", "ceiling")}
    absorption["floor"] = 0.36
    kw = dict(dimensions=(6.0, 5.0, 3.0), head_position=HEAD, rir_length_s=0.06,
              absorption=absorption)
    mic = FreeFieldArray(np.zeros((1, 3)))
    room, direct = HeadRoom(mic, engine="ism", max_order=1, **kw), HeadRoom(mic, engine="anechoic", **kw)
    cap = cap_preset("loudspeaker")
    facing = np.array([-0.3, -0.9, -0.6]) / np.linalg.norm([-0.3, -0.9, -0.6])
    d = RadiatingSource(cap, tuple(facing))
    refl_o = room.rir(SRC) - direct.rir(SRC)
    refl_d = room.rir(SRC, directivity=d) - direct.rir(SRC, directivity=d)
    image = SRC * np.array([1, 1, -1])
    emit = (HEAD - image) / np.linalg.norm(HEAD - image)
    right = emit * np.array([1, 1, -1]) @ facing
    wrong = emit @ facing
    f = np.fft.rfftfreq(8192, 1 / FS)
    band = (f > 100) & (f < 0.85 * FS / 2)
    ratio = _spec(refl_d)[0, band] / _spec(refl_o)[0, band]
    D_right = cap.pattern(f[band], [right])[:, 0]
    D_wrong = cap.pattern(f[band], [wrong])[:, 0]
    err = np.abs(ratio - D_right).max()
    assert err < 5e-4, err                     # measured 5e-5 (image positions: float32)
    assert np.abs(D_right - D_wrong).max() > 0.3


def _cardioid_file(path, n_dir=1500):
    """A GeneralFIR file of a frequency-independent cardioid (unit impulses scaled by
    0.5 + 0.5 cos), receivers 1 m around the origin, source facing +x."""
    g = fibonacci_grid(n_dir).vectors
    ir = np.zeros((1, n_dir, 32))
    ir[0, :, 4] = 0.5 + 0.5 * g[:, 0]
    s = sofar.Sofa("GeneralFIR")
    s.Data_IR = ir
    s.Data_SamplingRate = float(FS)
    s.Data_Delay = np.zeros((1, n_dir))
    s.SourcePosition, s.SourcePosition_Type, s.SourcePosition_Units = (
        np.zeros((1, 3)), "cartesian", "metre")
    s.ReceiverPosition = g
    sofar.write_sofa(str(path), s, compression=0)


def test_measured_cardioid_matches_the_first_order_path(tmp_path):
    """A measured, frequency-independent cardioid goes through the per-arrival and
    per-band path; it must reproduce the first-order cardioid: early part up to the
    interpolation error, tail energy exactly 1/Q of the omni's (Q of the interpolated
    pattern, within 1 % of 3)."""
    _cardioid_file(tmp_path / "card.sofa")
    pat = MeasuredPattern.from_sofa(tmp_path / "card.sofa", interpolation="linear")
    facing = tuple((HEAD - SRC) * np.array([1.0, -0.5, 1.0]))
    meas = RadiatingSource(pat, facing)
    first = SourceDirectivity("cardioid", facing)
    q = pat.directivity_factor([1000.0])[0]
    assert q == pytest.approx(3.0, rel=0.01)
    mic = FreeFieldArray(np.zeros((1, 3)))
    kw = dict(t60=0.4, head_position=HEAD, seed=5, rir_length_s=0.3)
    hyb = HeadRoom(mic, engine="hybrid", **kw)
    ism = HeadRoom(mic, engine="ism", max_order=hyb.max_order, **kw)
    e_m, e_f = ism.rir(SRC, directivity=meas), ism.rir(SRC, directivity=first)
    err = np.sqrt(np.sum((e_m - e_f) ** 2) / np.sum(e_f ** 2))
    assert err < 5e-3, err                     # measured 1.4e-3
    tail_m = hyb.rir(SRC, directivity=meas) - e_m
    tail_o = hyb.rir(SRC) - ism.rir(SRC)
    ratio = np.sum(tail_m ** 2) / np.sum(tail_o ** 2)
    assert ratio == pytest.approx(1 / q, rel=1e-9)   # measured 7e-16


def test_tail_follows_q_per_band():
    """The loudspeaker's tail energy relative to the omni's lies between its
    smallest and largest per-band 1/Q, and a pulsating sphere's (Q = 1 everywhere)
    tail equals the omni's."""
    mic = FreeFieldArray(np.zeros((1, 3)))
    kw = dict(t60=0.4, head_position=HEAD, seed=5, rir_length_s=0.3)
    hyb = HeadRoom(mic, engine="hybrid", **kw)
    ism = HeadRoom(mic, engine="ism", max_order=hyb.max_order, **kw)
    tail_o = hyb.rir(SRC) - ism.rir(SRC)
    pulsating = RadiatingSource(SphericalCap(0.12, 180.0))
    tail_p = hyb.rir(SRC, directivity=pulsating) - ism.rir(SRC, directivity=pulsating)
    np.testing.assert_allclose(tail_p, tail_o, rtol=0, atol=1e-9 * np.abs(tail_o).max())
    ls = RadiatingSource.towards(cap_preset("loudspeaker"), SRC, HEAD)
    tail_l = hyb.rir(SRC, directivity=ls) - ism.rir(SRC, directivity=ls)
    inv = ls.band_inverse_q(band_filters(hyb.filter_bank, FS, hyb.n_fft_tail), FS)
    ratio = np.sum(tail_l ** 2) / np.sum(tail_o ** 2)
    assert inv.min() < ratio < inv.max()
    assert ratio < 0.6                         # the loudspeaker radiates less power


# ------------------------------------------------------------------------ schema
def _scenario(**source_extra):
    src = {"name": "t", "role": "target", "azimuth_deg": 90.0, "distance_m": 1.0}
    src.update(source_extra)
    return {"name": "x", "room": {"dimensions_m": [6, 5, 3], "t60_s": 0.4},
            "head": {"position_m": [3.05, 2.45, 1.2]}, "sources": [src]}


def test_schema_frequency_dependent_directivity(tmp_path):
    from sim.radiation.spec import DirectivitySpec
    from sim.scenario import parse_scenario
    from sim.scene import source_directivity
    sc = parse_scenario(_scenario(directivity={"pattern": "loudspeaker", "facing": [0, 90]}))
    s = sc.scenes()[0].sources[0]
    d = source_directivity(s, sc.head.position_m)
    assert isinstance(d, RadiatingSource) and d.model == cap_preset("loudspeaker")
    np.testing.assert_allclose(d.facing, (1, 0, 0), atol=1e-12)
    sc = parse_scenario(_scenario(directivity={"pattern": "cap", "radius_m": 0.2,
                                               "half_angle_deg": 30.0}))
    assert source_directivity(sc.scenes()[0].sources[0], HEAD).model == SphericalCap(0.2, 30.0)
    _cardioid_file(tmp_path / "c.sofa")
    data = _scenario(directivity={"pattern": "sofa", "file": "c.sofa",
                                  "interpolation": "linear"})
    sc = parse_scenario(data, base_dir=tmp_path)
    d = source_directivity(sc.scenes()[0].sources[0], HEAD)
    assert isinstance(d.model, MeasuredPattern) and d.model.interpolation == "linear"
    base = {k: v for k, v in _scenario().items() if k != "sources"}
    st = parse_scenario({**base, "study": {"source_directivity": "talker"}}).study
    assert st.directivity_spec == DirectivitySpec("talker")
    st = parse_scenario({**base, "study": {"source_directivity": {
        "pattern": "cap", "radius_m": 0.15, "half_angle_deg": 20.0}}}).study
    assert st.directivity_spec.sized_model() == SphericalCap(0.15, 20.0)


@pytest.mark.parametrize("where,value,path,words", [
    ("source", {"pattern": "cap", "radius_m": 0.1}, "sources[0].directivity",
     "needs radius_m and half_angle_deg"),
    ("source", {"pattern": "sofa", "file": "nope.sofa"}, "sources[0].directivity.file",
     "directivity file not found"),
    ("source", {"pattern": "talker", "half_angle_deg": 0.0}, "sources[0].directivity",
     "half_angle_deg must lie in (0, 180]"),
    ("source", {"pattern": "loudspeaker", "interpolation": "cubic"},
     "sources[0].directivity.interpolation", "'nearest' or 'linear'"),
    ("study", "cap", "study.source_directivity", "give a section"),
    ("study", "shotgun", "study.source_directivity", "must be one of"),
    ("study", {"pattern": "loudspeaker", "facing": [0, 90]},
     "study.source_directivity.facing", "faces the head"),
    ("study", {"pattern": "talker", "radius": 1}, "study.source_directivity.radius",
     "unknown key"),
])
def test_schema_directivity_errors_one_line(tmp_path, where, value, path, words):
    from sim.scenario import ScenarioError, parse_scenario
    if where == "source":
        data = _scenario(directivity=value)
    else:
        data = {k: v for k, v in _scenario().items() if k != "sources"}
        data["study"] = {"source_directivity": value}
    with pytest.raises(ScenarioError) as e:
        parse_scenario(data, base_dir=tmp_path)
    msg = str(e.value)
    assert len(msg.splitlines()) == 1, msg
    assert path in msg and words in msg, msg


def test_study_rirs_use_the_loudspeaker(tmp_path):
    """The study's RIRs with study.source_directivity = loudspeaker are the room's
    RIRs of a RadiatingSource facing the head, cached under their own key."""
    from sim.cache import Cache
    from sim.evaluate.rirs import source_rirs
    from sim.radiation.spec import DirectivitySpec
    room = HeadRoom(FreeFieldArray(TWO_MICS), dimensions=(6.0, 5.0, 3.0), head_position=HEAD,
                    engine="anechoic")
    cache = Cache(tmp_path)
    spec = DirectivitySpec("loudspeaker")
    pos = [SRC]
    got = source_rirs(room, pos, cache=cache, room_params={"r": 1}, directivity=spec)
    k = np.asarray(next(iter(got)))                       # the position, as keyed
    exp = room.rir(k, directivity=RadiatingSource.towards(cap_preset("loudspeaker"), k, HEAD))
    assert np.array_equal(next(iter(got.values())), exp)
    omni = source_rirs(room, pos, cache=cache, room_params={"r": 1})
    again = source_rirs(room, pos, cache=cache, room_params={"r": 1}, directivity=spec)
    assert cache.stats.by_kind["rir"]["hits"] == 1          # the loudspeaker's own entry
    assert np.array_equal(next(iter(again.values())), exp)
    assert next(iter(omni.values())).shape == exp.shape


# ---------------------------------------------------------------- Monte-Carlo draws
def _mc_dict(**directivity):
    import yaml
    root = Path(__file__).resolve().parents[1]
    d = yaml.safe_load((root / "scenarios" / "montecarlo.yaml").read_text())
    d["room"]["engine"] = "anechoic"
    d["montecarlo"]["duration_s"] = 2.0
    d["montecarlo"]["look_step_deg"] = 10.0
    d["beamformer"].update(fir_length=256, grid_step_deg=10.0)
    if directivity:
        d["montecarlo"]["directivity"] = directivity
    return d, root / "scenarios"


def test_montecarlo_draws_directivity_and_facing(tmp_path):
    from sim import batch
    from sim.scenario import parse_scenario
    d0, base = _mc_dict()
    plain = parse_scenario(d0, base_dir=base)
    d, base = _mc_dict(patterns=["loudspeaker", "cardioid"], facing_error_deg={"uniform": [10, 30]})
    sc = parse_scenario(d, base_dir=base)
    seen = set()
    for i in range(12):
        p = batch.trial_params(sc, i)
        q = batch.trial_params(plain, i)
        # the scene itself is drawn as without directivity (own streams)
        assert p["target"]["azimuth_deg"] == q["target"]["azimuth_deg"]
        assert [x["azimuth_deg"] for x in p["interferers"]] == \
            [x["azimuth_deg"] for x in q["interferers"]]
        assert "directivity" not in q["target"]
        tsc = batch.trial_scenario(sc, p)
        for s, x in zip(tsc.scenes()[0].sources, [p["target"], *p["interferers"]]):
            dd = x["directivity"]
            seen.add(dd["pattern"])
            assert s.directivity == dd["pattern"] and 10 <= dd["facing_error_deg"] <= 30
            to_head = np.asarray(tsc.head.position_m) - s.position_m
            cos = np.asarray(s.facing) @ to_head / np.linalg.norm(to_head)
            assert np.degrees(np.arccos(cos)) == pytest.approx(dd["facing_error_deg"], abs=1e-6)
    assert seen == {"loudspeaker", "cardioid"}


def test_montecarlo_trial_uses_the_drawn_directivity(tmp_path):
    """A trial with drawn loudspeakers facing the head (anechoic room): its input
    fwSegSNR equals the omni trial's (on-axis response 1: the same RIRs); turned 90 deg
    away from the head they sound different."""
    from sim import batch
    from sim.scenario import ScenarioError, parse_scenario
    d, base = _mc_dict(patterns=["loudspeaker"])
    sc = parse_scenario(d, base_dir=base)
    plain = parse_scenario(_mc_dict()[0], base_dir=base)
    away = parse_scenario(_mc_dict(patterns=["loudspeaker"], facing_error_deg=90.0)[0],
                          base_dir=base)
    out = {}
    for name, s in (("ls", sc), ("omni", plain), ("away", away)):
        res = batch.run_batch(s, tmp_path / name, trials=1, workers=0, cache_dir=tmp_path / "c",
                              progress=False, write_report=False)
        assert not res.failed
        with batch.ResultStore(tmp_path / name / batch.STORE_NAME) as st:
            out[name] = st.rows()[0]["metrics"]
    assert out["ls"]["input_db"] == pytest.approx(out["omni"]["input_db"], abs=1e-6)
    assert abs(out["away"]["input_db"] - out["omni"]["input_db"]) > 0.1
    bad, base = _mc_dict(patterns=["cap"])
    with pytest.raises(ScenarioError, match=r"montecarlo\.directivity\.patterns\[0\]"):
        parse_scenario(bad, base_dir=base)


# ------------------------------------------------------------ sensitivity report
def test_sensitivity_report_calibrates_and_judges(tmp_path):
    """The report's calibration: the full omni run's level plus the paired difference
    to the batch's omni default-room run; 'reproduces' when input and 2-D output are
    both within MATCH_DB of the study's."""
    import pandas as pd

    from sim.batch import sensitivity as sens
    from sim.evaluate.tables import PAPER
    study = {k: float(np.mean(PAPER[90.0][k] + PAPER[73.3][k])) for k in
             ("input", "rlsfi_1d", "rlsfi_2d")}
    full = pd.DataFrame({"theta_int_deg": [90.0, 73.3], "input_db": [6.0, 7.0],
                         "rlsfi_1d_db": [8.0, 9.0], "rlsfi_2d_db": [10.0, 11.0]})
    full.to_csv(tmp_path / "full.csv", index=False)
    rows = []
    for p, dv in (("omni", 0.0), ("cardioid", 1.0), ("loudspeaker", 3.0)):
        for dims in sens.ROOMS:
            v = float(np.prod(dims))
            rows.append({"pattern": p, "room": "r", "volume_m3": v, "t60_s": 0.4, "trials": 3,
                         "input_db": 5.0 + 0.1 * dv, "rlsfi_1d_db": 7.0,
                         "rlsfi_2d_db": 9.0 + dv + (v > 500)})
    # loudspeaker in the large rooms: calibrated 2-D = 10.5 + 3 + 1 = 14.5 (study 14.04)
    files = sens.report(pd.DataFrame(rows), tmp_path / "full.csv", tmp_path)
    t = pd.read_csv(files[0])
    ref = t[(t.pattern == "cardioid") & (t.volume_m3 == 90.0)].iloc[0]
    assert ref.rlsfi_2d_cal_db == pytest.approx(10.5 + 1.0)
    assert ref.input_cal_db == pytest.approx(6.5 + 0.1)
    want = (t.pattern == "loudspeaker") & (t.volume_m3 > 500) \
        & (abs(6.5 + 0.3 - study["input"]) <= sens.MATCH_DB)
    assert list(t.reproduces) == list(want)
    assert files[2].stat().st_size > 10000
    assert "Reproducing combinations" in files[1].read_text() or not want.any()
    # --recalibrate: the batch means read back from the CSV, calibrated to another full
    # run: every calibrated level moves by the full run's change, the batch means stay
    full.assign(input_db=full.input_db - 0.2, rlsfi_2d_db=full.rlsfi_2d_db + 0.5).to_csv(
        tmp_path / "full2.csv", index=False)
    again = pd.read_csv(sens.report(sens.batch_means(files[0]), tmp_path / "full2.csv",
                                    tmp_path / "re")[0])
    np.testing.assert_allclose(again.rlsfi_2d_cal_db - t.rlsfi_2d_cal_db, 0.5, atol=2e-4)
    np.testing.assert_allclose(again.input_cal_db - t.input_cal_db, -0.2, atol=2e-4)
    np.testing.assert_allclose(again.rlsfi_1d_cal_db, t.rlsfi_1d_cal_db, atol=2e-4)
    pd.testing.assert_frame_equal(again[list(sens.BATCH_COLUMNS)],
                                  t[list(sens.BATCH_COLUMNS)])
    # a full study with voices drawn per repetition: calibrated to the repetitions that
    # speak the batch's talkers (repetition 1 here), named in the report
    pool = tmp_path / "pool"
    pool.mkdir()
    pd.concat([full.assign(repetition=0, input_db=full.input_db + 4.0),
               full.assign(repetition=1, input_db=full.input_db - 0.2)]).to_csv(
        pool / "results.csv", index=False)
    pd.DataFrame({"repetition": [0, 0, 1, 1], "role": ["target", "interferer"] * 2,
                  "voice": ["builtin:awb", "builtin:kal16", "builtin:slt", "builtin:rms"]}
                 ).to_csv(pool / "speech_manifest.csv", index=False)
    talkers = {"target": "builtin:slt", "interferer": "builtin:rms"}
    files = sens.report(sens.batch_means(files[0]), pool / "results.csv", tmp_path / "p",
                        talkers)
    np.testing.assert_allclose(pd.read_csv(files[0]).input_cal_db, again.input_cal_db,
                               atol=1e-9)
    assert "repetition 1 of 2, the one with the batch's talkers" in files[1].read_text()
    with pytest.raises(ValueError, match="no repetition has the batch's talkers"):
        sens.report(t, pool / "results.csv", tmp_path / "p",
                    {"target": "builtin:rms", "interferer": "builtin:slt"})
    t.drop(columns="rlsfi_1d_db").to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(ValueError, match="rlsfi_1d_db"):
        sens.batch_means(tmp_path / "bad.csv")


def test_variants_table_gap_closed():
    """The variants table: gap closed = (variant - omni) / (study - omni) of the 2-D
    output, per interferer height."""
    from sim.evaluate.tables import PAPER
    from sim.study.variants import variants_markdown
    s90, s73 = np.mean(PAPER[90.0]["rlsfi_2d"]), np.mean(PAPER[73.3]["rlsfi_2d"])
    acou = {r: {"drr": (1.0, 0.0, 2.0), "c50": (5.0, 4.0, 6.0)} for r in ("target", "interferer")}

    def row(label, d2):
        m = {th: {"input": 6.0, "rlsfi_1d": 8.0, "rlsfi_2d": v} for th, v in d2.items()}
        return {"label": label, "scenario": f"{label}.yaml", "results": "x", "duration_s": 15.0,
                "scenes": 84, "means": m, "acoustics": acou}
    omni = row("omni", {90.0: 10.0, 73.3: 11.0})
    half = row("loudspeaker", {90.0: (10.0 + s90) / 2, 73.3: 11.0 + (s73 - 11.0) / 4})
    text = variants_markdown([omni, half])
    line = next(x for x in text.splitlines() if x.startswith("| loudspeaker"))
    assert "| 50 % / 25 % |" in line and "+1.0 (+0.0..+2.0)" in line
    assert "| the study |" in text
