"""Scenario schema: the shipped study file, scene expansion and error reporting."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.scenario import (
    SOURCE_WALL_MARGIN_M,
    ScenarioError,
    load_scenario,
    parse_scenario,
)

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "scenarios" / "two_speaker.yaml"


@pytest.fixture(scope="module")
def shipped():
    return load_scenario(SHIPPED)


def _study_dict() -> dict:
    """The shipped study on the built-in head (no ``layout``: ``nao_like``, radius
    0.0875 m, no positions file), which the validation limits below are written for."""
    d = yaml.safe_load(SHIPPED.read_text())
    d["head"].pop("layout")
    d["head"]["radius_m"] = 0.0875
    return d


def _sources_dict() -> dict:
    """A valid scenario without a study: two explicit sources."""
    d = _study_dict()
    del d["study"]
    d["sources"] = [
        {"name": "talker", "role": "target", "azimuth_deg": 90.0, "distance_m": 1.0},
        {"name": "radio", "role": "interferer", "position_m": [4.0, 3.5, 1.5],
         "level_db": -3.0},
    ]
    return d


# --------------------------------------------------------------------------- shipped
def test_shipped_loads_and_counts(shipped):
    scenes = shipped.scenes()
    st_ = shipped.study
    n = len(st_.target_azimuths_deg) * len(st_.interferer_theta_deg) * len(
        st_.interferer_azimuths_deg)
    # 7 target azimuths x 2 interferer heights x 6 interferer azimuths; the issue's
    # "98" would need 7 interferer azimuths.
    assert (len(st_.target_azimuths_deg), len(st_.interferer_theta_deg),
            len(st_.interferer_azimuths_deg)) == (7, 2, 6)
    assert len(scenes) == n == 84 == shipped.n_scenes
    assert [s.index for s in scenes] == list(range(84))
    assert len({s.label for s in scenes}) == 84
    for s in scenes:
        assert [x.role for x in s.sources] == ["target", "interferer"]
        assert s.target_azimuth_deg is not None and s.interferer_theta_deg is not None
    assert shipped.fs == 16000 and shipped.room.t60_s == 0.4
    assert shipped.beamformer.wng_db == -20 and shipped.beamformer.fir_length == 1024
    assert shipped.beamformer.beamwidth_deg == 20
    assert shipped.speech.duration_s == 366


def test_shipped_geometry(shipped):
    head = np.asarray(shipped.head.position_m)
    assert head[2] == pytest.approx(1.2)
    for s in shipped.scenes():
        t, i = s.targets[0], s.interferers[0]
        # target on the horizontal 1 m circle at head height
        d = t.position_m - head
        assert np.hypot(d[0], d[1]) == pytest.approx(1.0)
        assert d[2] == pytest.approx(0.0, abs=1e-12)
        assert t.distance_m == pytest.approx(1.0) and t.theta_deg == 90
        # interferer: 1 m horizontal, raised by 1 / tan(theta)
        d = i.position_m - head
        assert np.hypot(d[0], d[1]) == pytest.approx(1.0)
        assert d[2] == pytest.approx(1.0 / math.tan(math.radians(s.interferer_theta_deg)),
                                     abs=1e-12)
        if s.interferer_theta_deg == 73.3:
            assert d[2] == pytest.approx(0.3, abs=0.002)
            assert i.distance_m == pytest.approx(math.hypot(1.0, d[2]))
        # head-frame direction reproduces the room position (yaw 0: frames parallel)
        for src in (t, i):
            v = src.direction.vectors[0] * src.distance_m
            np.testing.assert_allclose(head + v, src.position_m, atol=1e-12)
    # azimuth 90 in the head frame = straight ahead = +y in the room for yaw 0
    s90 = next(s for s in shipped.scenes() if s.target_azimuth_deg == 90)
    np.testing.assert_allclose(s90.targets[0].position_m - head, [0, 1, 0], atol=1e-12)
    s0 = next(s for s in shipped.scenes() if s.target_azimuth_deg == 0)
    np.testing.assert_allclose(s0.targets[0].position_m - head, [1, 0, 0], atol=1e-12)


def test_shipped_voices_exist(shipped):
    from sim.signals.speech import builtin_voices

    voices = builtin_voices()
    for spec in (shipped.speech.target, shipped.speech.interferer):
        assert spec.startswith("builtin:") and spec.split(":", 1)[1] in voices
    assert shipped.speech.target != shipped.speech.interferer
    # the study's voice pool: at least four built-in talkers, each once
    pool = shipped.speech.voices
    assert len(pool) >= 4 and len(set(pool)) == len(pool)
    assert all(s.startswith("builtin:") and s.split(":", 1)[1] in voices for s in pool)


def test_voice_pool_errors_name_the_field():
    d = _sources_dict()
    d["speech"]["voices"] = ["builtin:rms", "builtin:rms"]
    msg = _err(d)
    assert "speech.voices" in msg and "twice" in msg


def test_yaw_rotates_head_frame():
    d = _sources_dict()
    d["head"]["yaw_deg"] = 90.0          # facing -x
    sc = parse_scenario(d)
    s = sc.scenes()[0]
    head = np.asarray(sc.head.position_m)
    t = s.source("talker")
    np.testing.assert_allclose(t.position_m - head, [-1, 0, 0], atol=1e-12)
    assert t.azimuth_deg == 90
    # the absolute source is brought back into the head frame
    r = s.source("radio")
    v = r.direction.vectors[0] * r.distance_m
    np.testing.assert_allclose(head + sc.head.rotation @ v, r.position_m, atol=1e-12)
    assert r.level_db == -3.0 and s.levels_db == {"talker": 0.0, "radio": -3.0}
    assert s.speech["talker"] == sc.speech.target
    assert s.target_azimuth_deg is None


def test_beamformer_section_precedence_entry_over_section_over_own_default():
    """A section value reaches only the methods that have that parameter and only when
    written; a method's own entry wins; nothing written keeps each method's default."""
    from beamforming.registry import method_params

    d = _sources_dict()
    d["beamformer"] = {"methods": ["rlsfi_1d", "das", "mvdr_oracle"]}
    bf = parse_scenario(d).beamformer
    assert bf.method_params() == {"rlsfi_1d": {}, "das": {}, "mvdr_oracle": {}}
    assert method_params("mvdr_oracle")["wng_db"] is None       # no bound stays no bound
    assert bf.describe().splitlines()[2] == "mvdr_oracle: noise_csd=None, wng_db=None"
    d["beamformer"] = {"methods": ["rlsfi_1d", "das", {"rlsfi_2d": {"wng_db": -10}},
                                   "mvdr_oracle"], "wng_db": -15, "beamwidth_deg": 30}
    bf = parse_scenario(d).beamformer
    assert bf.method_params() == {"rlsfi_1d": {"wng_db": -15.0, "beamwidth_deg": 30.0},
                                  "das": {},
                                  "rlsfi_2d": {"wng_db": -10.0, "beamwidth_deg": 30.0},
                                  "mvdr_oracle": {"wng_db": -15.0}}
    lines = bf.describe().splitlines()
    assert lines[0] == ("rlsfi_1d: wng_db=-15.0 (beamformer section; own default -20.0), "
                        "beamwidth_deg=30.0 (beamformer section; own default 20.0), "
                        "grid_step_deg=5.0, plane_theta_deg=90.0")
    assert lines[1] == "das: no parameters"
    assert lines[2].startswith("rlsfi_2d: wng_db=-10.0 (own entry; own default -20.0)")
    assert lines[3] == ("mvdr_oracle: noise_csd=None, wng_db=-15.0 (beamformer section; own "
                        "default None)")


def test_defaults():
    d = _sources_dict()
    for k in ("beamformer", "metrics", "speech"):
        d.pop(k)
    sc = parse_scenario(d)
    assert sc.metrics == ["fwsegsnr", "si_sdr"]
    assert sc.beamformer.names == ("rlsfi_1d", "rlsfi_2d")
    # nothing written in the section: each method keeps its own defaults
    assert sc.beamformer.grid_step_deg is None and sc.beamformer.sphere_grid_step_deg == 5
    assert sc.beamformer.method_params() == {"rlsfi_1d": {}, "rlsfi_2d": {}}
    assert sc.speech.duration_s == 366 and sc.speech.quick_duration_s == 15
    assert sc.n_scenes == 1


# --------------------------------------------------------------------------- paths
def test_relative_sofa_path_resolves(tmp_path):
    (tmp_path / "heads").mkdir()
    sofa = tmp_path / "heads" / "kemar.sofa"
    from sim.geometry import ring_grid
    from sim.head.sofa import write_sofa
    from sim.head.sphere import RigidSphereHead, nao_like_head

    # read at load (its receivers counted): a real, small SOFA file
    write_sofa(RigidSphereHead(mic_directions=nao_like_head().mic_directions[:2]), sofa,
               ring_grid(90.0, 90.0), fs=16000, n_taps=32)
    d = _sources_dict()
    d["head"] = {"model": "sofa", "sofa_path": "heads/kemar.sofa",
                 "position_m": [2.8, 2.2, 1.2]}
    p = tmp_path / "sub.yaml"
    p.write_text(yaml.safe_dump(d))
    sc = load_scenario(p)
    assert Path(sc.head.sofa_path) == sofa
    # the same file elsewhere: relative to the scenario file, not the working dir
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "s.yaml").write_text(yaml.safe_dump(d))
    with pytest.raises(ScenarioError) as e:
        load_scenario(other / "s.yaml")
    assert "head.sofa_path" in str(e.value) and "not found" in str(e.value)
    assert str(other / "s.yaml") in str(e.value)


def test_sofa_requires_path():
    d = _sources_dict()
    d["head"]["model"] = "sofa"
    with pytest.raises(ScenarioError, match=r"head\.sofa_path: required"):
        parse_scenario(d)


def test_relative_speech_dir(tmp_path):
    import soundfile as sf

    (tmp_path / "voice").mkdir()
    sf.write(tmp_path / "voice" / "a.wav", np.sin(np.arange(1600) * 0.1), 16000)
    d = _sources_dict()
    d["sources"][0]["speech"] = "voice"
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    sc = load_scenario(p)
    assert Path(sc.sources[0].speech) == tmp_path / "voice"


# --------------------------------------------------------------------------- messages
def _err(d) -> str:
    with pytest.raises(ScenarioError) as e:
        parse_scenario(d, source="x.yaml")
    assert isinstance(e.value, ValueError)
    return str(e.value)


def test_messages_are_one_line_per_problem():
    d = _sources_dict()
    d["room"]["t60_s"] = -1
    d["room"]["engine"] = "foo"
    d["bogus"] = 1
    msg = _err(d)
    lines = msg.splitlines()
    assert len(lines) == 3
    assert all(line.startswith("x.yaml: ") for line in lines)
    assert "x.yaml: room.t60_s: must be > 0 s (got -1)" in lines
    assert any("room.engine: must be a room engine, one of hybrid, ism, anechoic (got 'foo';"
               in line for line in lines)
    assert any(line.startswith("x.yaml: bogus: unknown key (allowed: name, fs,") for line in lines)


def test_unreachable_t60_message():
    d = _sources_dict()
    d["room"]["t60_s"] = 0.05
    msg = _err(d)
    assert "room.t60_s" in msg and "not reachable" in msg and "Sabine" in msg


def test_unknown_voice_lists_builtins():
    from sim.signals.speech import builtin_voices

    d = _sources_dict()
    d["speech"]["target"] = "builtin:nobody"
    msg = _err(d)
    assert "speech.target" in msg
    for v in builtin_voices():
        assert v in msg


def test_yaml_errors_are_wrapped(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\nroom: [1, 2\n")
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert "invalid YAML" in str(e.value) and "line" in str(e.value)
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ScenarioError, match="mapping"):
        load_scenario(tmp_path / "list.yaml")


def test_exactly_one_room_shape_and_absorption():
    d = _sources_dict()
    d["room"]["mesh"] = "room.obj"
    d["room"].pop("dimensions_m")
    assert "room.mesh" in _err(d)
    d = _sources_dict()
    d["room"].pop("dimensions_m")
    assert "exactly one of 'dimensions_m'" in _err(d)
    d = _sources_dict()
    d["room"]["absorption"] = 0.3
    assert "either 't60_s' or 'absorption'" in _err(d)


def test_absorption_forms():
    d = _sources_dict()
    del d["room"]["t60_s"]
    for a in (0.3, [0.1, 0.2, 0.3], "hard_surface",
              {"default": 0.2, "floor": "concrete_floor", "ceiling": [0.5, 0.6]}):
        d["room"]["absorption"] = a
        parse_scenario(d)
    d["room"]["absorption"] = {"floor": 0.2}
    assert "missing" in _err(d)
    d["room"]["absorption"] = {"roof": 0.2, "default": 0.1}
    assert "room.absorption.roof: unknown wall" in _err(d)
    d["room"]["absorption"] = "no_such_material"
    assert "room.absorption: unknown pyroomacoustics material" in _err(d)


# --------------------------------------------------------------------------- property
_POSITIVE = [  # (path, expected message path)
    (("room", "t60_s"), "room.t60_s"),
    (("room", "dimensions_m", 0), "room.dimensions_m[0]"),
    (("room", "dimensions_m", 2), "room.dimensions_m[2]"),
    (("head", "radius_m"), "head.radius_m"),
    (("fs",), "fs"),
    (("speech", "duration_s"), "speech.duration_s"),
    (("speech", "quick_duration_s"), "speech.quick_duration_s"),
    (("sources", 0, "distance_m"), "sources[0].distance_m"),
    (("beamformer", "fir_length"), "beamformer.fir_length"),
    (("beamformer", "beamwidth_deg"), "beamformer.beamwidth_deg"),
    (("beamformer", "grid_step_deg"), "beamformer.grid_step_deg"),
]
_SECTIONS = [(), ("room",), ("head",), ("speech",), ("beamformer",), ("sources", 0),
             ("sources", 1)]
_NUM_BAD = ["abc", [1, 2], {"a": 1}, True]
_LIST_BAD = ["abc", 3, {"a": 1}, True]
_TYPED = [  # (path, message path, wrong-typed values)
    (("room", "t60_s"), "room.t60_s", _NUM_BAD),
    (("head", "position_m"), "head.position_m", _LIST_BAD),
    (("head", "yaw_deg"), "head.yaw_deg", _NUM_BAD + [None]),
    (("fs",), "fs", _NUM_BAD + [16000.5, None]),
    (("seed",), "seed", _NUM_BAD + [7.25]),
    (("sources", 0, "azimuth_deg"), "sources[0].azimuth_deg", _NUM_BAD),
    (("sources", 1, "level_db"), "sources[1].level_db", _NUM_BAD + [None]),
    (("room", "air_absorption"), "room.air_absorption", ["abc", 3, [1], {"a": 1}]),
    (("name",), "name", [3, [1], {"a": 1}, True]),
    (("beamformer", "methods"), "beamformer.methods", _LIST_BAD),
    (("metrics",), "metrics", _LIST_BAD),
    (("room",), "room", ["abc", 3, [1, 2], True]),
    (("head", "mismatch"), "head.mismatch", ["abc", 3, [1, 2], True]),
    (("room", "dimensions_m", 1), "room.dimensions_m[1]", ["abc", [1], {"a": 1}, True]),
]
_ENUMS = [(("room", "engine"), "room.engine"), (("head", "model"), "head.model"),
          (("sources", 0, "role"), "sources[0].role"),
          (("metrics", 0), "metrics[0]"), (("beamformer", "methods", 0), "beamformer.methods[0]")]
_names = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=10)


def _get(d, path):
    for p in path:
        d = d[p]
    return d


def _set(d, path, value):
    _get(d, path[:-1])[path[-1]] = value


@st.composite
def broken(draw):
    """(broken scenario dict, message path it must mention)."""
    d = _sources_dict()
    kind = draw(st.sampled_from(["unknown", "type", "nonpositive", "outside", "in_head",
                                 "t60", "speech", "enum", "missing"]))
    if kind == "unknown":
        sec = draw(st.sampled_from(_SECTIONS))
        key = draw(_names.filter(lambda k: k not in _get(d, sec)))
        key = "x_" + key  # never a real field name
        _get(d, sec)[key] = draw(st.integers() | st.text(max_size=5))
        where = ".".join(str(p) for p in sec) if sec else ""
        where = where.replace("sources.0", "sources[0]").replace("sources.1", "sources[1]")
        return d, (f"{where}.{key}" if where else key)
    if kind == "type":
        path, msg, bad_values = draw(st.sampled_from(_TYPED))
        _set(d, path, draw(st.sampled_from(bad_values)))
        return d, msg
    if kind == "nonpositive":
        path, msg = draw(st.sampled_from(_POSITIVE))
        v = draw(st.sampled_from([0, -1, -0.5, -1e9]))
        if path[-1] == "fir_length":
            v = int(draw(st.integers(-100, 15)))
        _set(d, path, v)
        return d, msg
    if kind == "outside":
        axis = draw(st.integers(0, 2))
        dims = d["room"]["dimensions_m"]
        v = draw(st.one_of(
            st.floats(-50, SOURCE_WALL_MARGIN_M * 0.99),
            st.floats(dims[axis] - SOURCE_WALL_MARGIN_M * 0.99, dims[axis] + 50)))
        d["sources"][1]["position_m"][axis] = v
        return d, "sources[1].position_m"
    if kind == "in_head":
        r = draw(st.floats(1e-6, 0.0975))
        d["sources"][0]["distance_m"] = r
        return d, "sources[0]"
    if kind == "t60":
        d["room"]["t60_s"] = draw(st.floats(1e-4, 0.11))   # Sabine minimum 0.115 s
        return d, "room.t60_s"
    if kind == "speech":
        which = draw(st.sampled_from(["target", "interferer", "source"]))
        spec = draw(st.sampled_from(["builtin:nobody", "/nonexistent/dir", "no_such_*.wav",
                                     "builtin:"]))
        if which == "source":
            d["sources"][1]["speech"] = spec
            return d, "sources[1].speech"
        d["speech"][which] = spec
        return d, f"speech.{which}"
    if kind == "enum":
        path, msg = draw(st.sampled_from(_ENUMS))
        _set(d, path, draw(_names.map(lambda s: "zz" + s)))
        return d, msg
    # missing required fields
    path, msg = draw(st.sampled_from([(("head", "position_m"), "head.position_m"),
                                      (("room",), "room"), (("name",), "name"),
                                      (("sources", 0, "role"), "sources[0].role"),
                                      (("sources", 1, "name"), "sources[1].name")]))
    del _get(d, path[:-1])[path[-1]]
    return d, msg


@settings(max_examples=150,            # derandomised: the headroom profile (conftest.py)
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(broken())
def test_broken_scenarios_give_one_clear_error(case):
    d, path = case
    try:
        parse_scenario(copy.deepcopy(d), source="case.yaml")
    except ScenarioError as exc:
        assert isinstance(exc, ValueError)
        msg = str(exc)
        assert "Traceback" not in msg and "pydantic" not in msg.lower()
        assert any(f"case.yaml: {path}" in line for line in msg.splitlines()), msg
        assert all(line.startswith("case.yaml: ") for line in msg.splitlines())
    else:
        pytest.fail(f"no error for a broken scenario (expected {path})")


@pytest.mark.parametrize("distance_m, refused", [
    (0.0875 + 0.01, True),          # exactly on the clearance limit (0.09749999999999999)
    (0.0975, True),                 # the same limit written in decimal
    (0.0975 + 0.5e-9, True),        # within the 1e-9 m tolerance of sim.limits
    (0.0975 + 1e-6, False),         # clear of the head by 1 um
])
def test_source_on_the_clearance_limit(distance_m, refused):
    """A source on radius + CLEARANCE_M is inside the clearance, however the sum rounds."""
    d = _sources_dict()
    d["sources"][0]["distance_m"] = distance_m
    if refused:
        assert "x.yaml: sources[0]: source 'talker' is inside the head" in _err(d)
    else:
        parse_scenario(d)


def test_valid_dicts_pass():
    parse_scenario(_sources_dict())
    parse_scenario(_study_dict())


def test_study_with_a_target_source_rejected():
    # beside a study grid, sources are fixed extra interferers only
    d = _study_dict()
    d["sources"] = _sources_dict()["sources"]
    msg = _err(d)
    assert "sources[0].role" in msg and "pass role: interferer" in msg


def test_study_source_outside_room_names_grid():
    d = _study_dict()
    d["study"]["target_distance_m"] = 3.0
    msg = _err(d)
    assert "study.target_azimuths_deg[6]" in msg and "outside the room" in msg


def test_head_near_wall():
    d = _sources_dict()
    d["head"]["position_m"] = [0.05, 2.2, 1.2]
    d["sources"] = [{"name": "t", "role": "target", "position_m": [1.0, 2.0, 1.2]}]
    msg = _err(d)
    assert "head.position_m[0]" in msg and "head radius" in msg


def test_mic_count_consistency():
    d = _sources_dict()
    d["head"]["n_mics"] = 4
    assert "head.n_mics: is 4 but the default layout has 12" in _err(d)
    d["head"]["mic_directions_deg"] = [[90, 90], [270, 90], [0, 90], [180, 90]]
    sc = parse_scenario(d)
    assert sc.head.mic_directions.n == 4
    d["head"]["mic_directions_deg"][1] = [270, 200]
    assert "head.mic_directions_deg[1][1]" in _err(d)


def test_unreachable_long_t60():
    d = _sources_dict()
    d["room"]["t60_s"] = 100.0
    msg = _err(d)
    assert "room.t60_s" in msg and "not reachable" in msg


# --------------------------------------------------------------------------- heads
def test_build_heads(tmp_path):
    from sim.geometry import ring_grid
    from sim.head.freefield import FreeFieldArray
    from sim.head.sofa import SofaHead, write_sofa
    from sim.head.sphere import RigidSphereHead, nao_like_head
    from sim.scene import build_head

    d = _sources_dict()
    h = build_head(parse_scenario(d))
    assert isinstance(h, RigidSphereHead) and h.n_mics == 12
    np.testing.assert_allclose(h.mic_positions_m, nao_like_head().mic_positions_m)
    assert h.source_distance == nao_like_head().source_distance == 1.1   # as measured in the study
    d["head"]["design_distance_m"] = None
    assert build_head(parse_scenario(d)).source_distance is None         # plane waves
    d["head"]["design_distance_m"] = 0.05
    assert "head.design_distance_m: must exceed radius_m" in _err(d)
    del d["head"]["design_distance_m"]
    d["head"]["model"] = "freefield"
    d["head"]["mic_directions_deg"] = [[90, 90], [270, 90], [0, 45]]
    d["head"]["radius_m"] = 0.05
    h = build_head(parse_scenario(d))
    assert isinstance(h, FreeFieldArray) and h.n_mics == 3
    np.testing.assert_allclose(np.linalg.norm(h.mic_positions_m, axis=1), 0.05)
    # a SOFA head written next to the scenario, referenced relatively
    write_sofa(RigidSphereHead(mic_directions=nao_like_head().mic_directions[:4]),
               tmp_path / "four.sofa", ring_grid(90.0, 30.0), fs=16000, n_taps=64)
    d["head"] = {"model": "sofa", "sofa_path": "four.sofa", "n_mics": 4,
                 "position_m": [2.8, 2.2, 1.2]}
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    sc = load_scenario(p)
    h = build_head(sc)
    assert isinstance(h, SofaHead) and h.n_mics == 4
    d["head"]["n_mics"] = 5
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(ScenarioError, match=r"head\.n_mics: is 5 but the SOFA file has 4"):
        load_scenario(p)


@pytest.mark.parametrize("path", sorted((ROOT / "scenarios").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_scenario_loads(path):
    """Each scenario file in scenarios/ passes the full validation (the KEMAR one only
    where the shared data folder is checked out beside the repository)."""
    text = path.read_text()
    if "shared/data" in text and not (ROOT.parent / "shared" / "data").is_dir():
        pytest.skip(f"{path.name} needs ../shared/data, which is not checked out beside the repo")
    sc = load_scenario(path)
    assert sc.name == path.stem
    assert sc.montecarlo is not None or len(sc.scenes()) >= 1
