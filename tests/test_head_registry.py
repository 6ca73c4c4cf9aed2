"""The head-model registry: the package's models registered through
``register_head_model``, every registered model passing the HeadModel contract, a
plugin's head model named by a scenario, and one-line problems at load."""

import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from beamforming import design_weights
from sim.geometry import Directions
from sim.head import (
    HEAD_MODELS,
    FreeFieldArray,
    RigidSphereHead,
    check_head,
    check_head_model,
    make_head,
    register_head_model,
)
from sim.head.contract import HeadContractError
from sim.head.sphere import nao_like_head
from sim.scenario import ScenarioError, parse_scenario
from sim.scenario.registries import registries_text
from sim.scene import build_head

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "plugin_head.py"
BUILTIN = ("sphere", "sofa", "freefield", "mesh")


def _scenario(**head) -> dict:
    d = yaml.safe_load((ROOT / "scenarios" / "two_speaker.yaml").read_text())
    d["head"] = {"position_m": d["head"]["position_m"], **head}
    return d


def _err(d) -> str:
    with pytest.raises(ScenarioError) as e:
        parse_scenario(d, source="x.yaml")
    assert "\n" not in str(e.value)
    return str(e.value)


def test_builtin_models_registered_in_order_with_what_they_read():
    assert tuple(HEAD_MODELS)[:4] == BUILTIN
    assert HEAD_MODELS["sofa"].keys == ("sofa_path", "sofa_interpolation")
    assert "sofa_path" in HEAD_MODELS["sofa"].required
    assert "mesh_path" in HEAD_MODELS["mesh"].required and "layout" in HEAD_MODELS["mesh"].keys
    assert all(HEAD_MODELS[n].params == {} for n in BUILTIN)
    head = make_head("freefield", layout="nao_like")
    assert isinstance(head, FreeFieldArray)
    np.testing.assert_array_equal(head.mic_positions_m, nao_like_head().mic_positions_m)
    assert isinstance(make_head(), RigidSphereHead)
    with pytest.raises(ValueError, match="head model must be one of sphere, sofa"):
        make_head("nope")


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n == "mesh"
                                  else n for n in HEAD_MODELS])
def test_every_registered_head_model_passes_the_contract(name, tmp_path):
    head = check_head_model(name, tmp_path)
    assert head.n_mics >= 1


class _Broken:
    """A head that breaks one rule at a time (``rule``)."""

    def __init__(self, rule):
        self.rule = rule
        self.mic_positions_m = nao_like_head().mic_positions_m[:3]

    @property
    def n_mics(self):
        return 4 if self.rule == "n_mics" else 3

    def describe(self):
        return "two\nlines" if self.rule == "describe" else "a broken head"

    def transfer(self, freqs_hz, directions, distance=None):
        f = np.asarray(freqs_hz, dtype=float)
        if np.any(f < 0) and self.rule != "negative":
            raise ValueError("negative frequency")
        h = RigidSphereHead(mic_directions=nao_like_head().mic_directions[:3]).transfer(
            np.abs(f), directions, distance)
        if self.rule == "shape":
            return np.swapaxes(h, 1, 2)
        if self.rule == "nan":
            h[0, 0, 0] = np.nan
        if self.rule == "coupled":             # depends on the other directions asked
            h = h * directions.n
        return h


@pytest.mark.parametrize("rule, words", [
    ("ok", None), ("n_mics", "n_mics is 4"), ("describe", "one non-empty line"),
    ("shape", "must have shape (F, D, N)"), ("nan", "complex and finite"),
    ("coupled", "each frequency and direction its own"), ("negative", "negative frequency"),
])
def test_the_contract_check_fails_for_each_broken_rule(rule, words):
    if words is None:
        check_head(_Broken(rule))
        return
    with pytest.raises(HeadContractError) as e:
        check_head(_Broken(rule), "broken")
    assert str(e.value).startswith("head broken: ") and words in str(e.value)
    assert "\n" not in str(e.value)


def test_register_head_model_checks(clean_registries):
    with pytest.raises(ValueError, match="identifier"):
        register_head_model("a b", description="x")
    with pytest.raises(ValueError, match="needs a description"):
        register_head_model("x_head", description="")
    with pytest.raises(ValueError, match="registered twice"):
        register_head_model("sphere", description="again")(lambda *, radius_m=None: None)
    with pytest.raises(ValueError, match="keyword parameters only"):
        register_head_model("x_head", description="x")(lambda radius_m, /: None)
    with pytest.raises(ValueError, match="'n' is no head option .* and has no default"):
        register_head_model("x_head", description="x")(lambda *, n: None)
    with pytest.raises(ValueError, match="required sofa_path but its builder does not"):
        register_head_model("x_head", description="x", required=["sofa_path"])(
            lambda *, radius_m=None: None)
    assert "x_head" not in HEAD_MODELS


def test_a_plugin_head_model_from_a_scenario(clean_registries):
    d = _scenario(model="ring_array", params={"n_ring": 6}, radius_m=0.06)
    d["plugins"] = [str(PLUGIN)]
    sc = parse_scenario(d, source="x.yaml")
    head = build_head(sc)
    assert isinstance(head, FreeFieldArray) and head.n_mics == 6
    np.testing.assert_allclose(np.linalg.norm(head.mic_positions_m, axis=1), 0.06)
    np.testing.assert_allclose(head.mic_positions_m[0], [0.0, 0.06, 0.0], atol=1e-15)
    assert sc.head.mic_count == 6
    check_head_model("ring_array")                  # the plugin passes the same contract
    # its head designs like any other: delay-and-sum at the front is distortionless
    w = design_weights("das", head, np.array([500.0, 1000.0]),
                       Directions.from_degrees([90.0], [90.0]))
    a = head.transfer(np.array([500.0, 1000.0]), Directions.from_degrees([90.0], [90.0]))
    np.testing.assert_allclose(np.einsum("fn,fn->f", w, a[:, 0]), 1.0, atol=1e-12)
    assert "ring_array: n_ring microphones" in registries_text()
    assert "params n_ring=8" in registries_text()


@pytest.mark.parametrize("head, words", [
    (dict(model="ring_array", params={"n": 3}), "head.params: head model 'ring_array' "
     "takes no parameter n (its parameters: n_ring)"),
    (dict(model="ring_array", params={"n_ring": 1}), "head.model: the ring_array head "
     "cannot be built: n_ring must be an integer in [2, 64]"),
    (dict(model="ring_array", params={"n_ring": "six"}), "head.model: the ring_array head "
     "cannot be built: n_ring must be an integer"),
    (dict(model="ring_array", params={"n_ring": 2.5}), "n_ring must be an integer in"),
    (dict(model="ring_array", n_mics=5), "head.n_mics: is 5 but the ring_array head has "
     "8 microphones"),
    (dict(model="ring_array", layout="ears"), "head.layout: only used with models "
     "'sphere', 'freefield', 'mesh' (model is 'ring_array'); remove it"),
    (dict(model="sphere", params={"n_ring": 6}), "head.params: head model 'sphere' takes "
     "no parameter n_ring (its parameters: none)"),
    (dict(model="sofa", sofa_path="x.sofa", layout="ears"), "head.layout: only used with "
     "models"),
    (dict(model="freefield", sofa_interpolation="spherical_harmonics"),
     "head.sofa_interpolation: only used with model 'sofa' (model is 'freefield')"),
    (dict(model="zz_head"), "head.model: must be a head model, one of sphere, sofa, "
     "freefield, mesh, ring_array"),
])
def test_head_model_problems_are_one_line(head, words, clean_registries, tmp_path):
    (tmp_path / "x.sofa").write_bytes(b"")
    d = _scenario(**head)
    d["plugins"] = [str(PLUGIN)]
    with pytest.raises(ScenarioError) as e:
        parse_scenario(d, base_dir=tmp_path, source="x.yaml")
    msg = str(e.value)
    assert words in msg and "\n" not in msg, msg


def test_a_failing_head_plugin_registers_nothing(tmp_path, clean_registries):
    path = tmp_path / "bad_head.py"
    path.write_text(textwrap.dedent('''
        from sim.head import FreeFieldArray, register_head_model

        @register_head_model("half_done", description="registered, then the file fails")
        def half_done(*, radius_m=None):
            return FreeFieldArray([[0.0, 0.05, 0.0]])

        raise RuntimeError("broken on purpose")
    '''))
    d = _scenario(model="half_done")
    d["plugins"] = [str(path)]
    msg = _err(d)
    assert "plugins: plugin" in msg and "RuntimeError: broken on purpose" in msg
    assert "half_done" not in HEAD_MODELS


def test_a_plugin_builder_that_raises_anything_is_one_line(clean_registries):
    @register_head_model("raises_type_error", description="fails with a TypeError")
    def _bad(*, radius_m=None):
        raise TypeError("unsupported operand")

    msg = _err(_scenario(model="raises_type_error"))
    assert "head.model: the raises_type_error head cannot be built: TypeError: " \
           "unsupported operand" in msg
