"""The beamformer interface: every method by name, parameters checked, RLSFI unchanged."""

import numpy as np
import pytest

import beamforming
from beamforming import METHODS, design_beamformer, design_weights, method_params
from beamforming.fir import fir_freqs
from sim.geometry import Directions
from sim.head import default_head


@pytest.fixture(scope="module")
def head():
    return default_head()


LOOK = Directions.from_degrees(90, 90)


def test_study_methods_registered():
    assert {"rlsfi_1d", "rlsfi_2d"} <= set(METHODS)
    assert METHODS["rlsfi_2d"].kind == "fixed"
    assert method_params("rlsfi_2d") == {"wng_db": -20.0, "beamwidth_deg": 20.0,
                                         "grid_step_deg": 5.0}


@pytest.mark.parametrize("dim", ["1d", "2d"])
def test_rlsfi_through_registry_equals_direct_design(head, dim):
    # The registry is a thin layer: it must give exactly the weights of the direct path.
    freqs = fir_freqs(64, 16000)
    w = design_weights(f"rlsfi_{dim}", head, freqs, LOOK, wng_db=-10.0)
    des, _ = design_beamformer(head, LOOK, dim=dim, wng_db=-10.0, length=64,
                               infeasible="max_wng")
    np.testing.assert_array_equal(w, des.weights)
    assert w.shape == (freqs.size, head.n_mics)


def test_unknown_method_and_parameter_are_refused(head):
    f = fir_freqs(16, 16000)
    with pytest.raises(ValueError, match=r"unknown beamformer method 'nope'.*rlsfi_1d"):
        design_weights("nope", head, f, LOOK)
    with pytest.raises(ValueError, match=r"no parameter 'wng'.*wng_db"):
        design_weights("rlsfi_2d", head, f, LOOK, wng=-10)
    with pytest.raises(ValueError, match="look"):
        design_weights("rlsfi_2d", head, f, Directions.from_degrees([0, 90], [90, 90]))


def test_register_refuses_duplicates():
    with pytest.raises(ValueError, match="registered twice"):
        beamforming.register("rlsfi_2d")(lambda head, freqs_hz, look, *, transfer: None)


@pytest.fixture
def restore_methods():
    saved = dict(METHODS)
    yield
    METHODS.clear()
    METHODS.update(saved)


def _zeros(head, freqs_hz, look, *, transfer, wng_db: float = -20.0, noise_csd=None):
    return np.zeros((len(freqs_hz), head.n_mics), complex)


def test_polynomial_steering_is_an_attribute_not_a_name(restore_methods, tmp_path):
    """A method is polynomial when registered with ``polynomial``, whatever its name:
    the moving study's checks and the follow steering read the attribute."""
    import yaml

    from sim.scenario import ScenarioError, parse_scenario
    from sim.study.follow import follow_steering

    assert beamforming.polynomial_method_names() == ("rlsfip_1d", "rlsfip_2d")
    beamforming.register("rlsfip_lookalike", colour="black")(_zeros)
    beamforming.register("my_steerable", colour="white",
                         polynomial=METHODS["rlsfip_1d"].polynomial)(_zeros)
    assert not METHODS["rlsfip_lookalike"].is_polynomial
    assert METHODS["my_steerable"].is_polynomial
    assert follow_steering("rlsfip_lookalike") == "bank"
    assert follow_steering("my_steerable") == "polynomial"
    with pytest.raises(ValueError, match=r"'rlsfip_lookalike' is not polynomial; pass one "
                                         r"of rlsfip_1d, rlsfip_2d, my_steerable"):
        beamforming.polynomial_design("rlsfip_lookalike", None, None, None)
    with pytest.raises(ValueError, match="polynomial of method 'tp_p' must be a callable"):
        beamforming.register("tp_p", polynomial="yes")

    from pathlib import Path
    d = yaml.safe_load((Path(__file__).resolve().parents[1] / "scenarios" /
                        "nodding_head.yaml").read_text())
    d["motion"]["steering"] = ["polynomial"]
    d["beamformer"]["methods"] = ["my_steerable"]
    parse_scenario(d, source="t.yaml")                   # accepted: polynomial by attribute
    d["beamformer"]["methods"] = ["rlsfip_lookalike"]
    with pytest.raises(ScenarioError, match=r"needs polynomial methods only \(rlsfip_1d, "
                                            r"rlsfip_2d, my_steerable\); beamformer.methods "
                                            r"also lists rlsfip_lookalike"):
        parse_scenario(d, source="t.yaml")


def test_scene_params_that_no_study_fills_are_refused_at_registration(restore_methods):
    with pytest.raises(ValueError, match=r"method 'tp_s': scene parameter 'wng_db' is filled "
                                         r"by no study; scene_params may list only "
                                         r"noise_csd, null_directions_deg"):
        beamforming.register("tp_s", scene_params=("wng_db",))
    with pytest.raises(ValueError, match=r"method 'tp_s': scene parameter "
                                         r"'null_directions_deg' is not one of its keyword "
                                         r"parameters \(wng_db, noise_csd\)"):
        beamforming.register("tp_s", scene_params=("null_directions_deg",))(_zeros)
    with pytest.raises(ValueError, match="a tuple of parameter names, got the string"):
        beamforming.register("tp_s", scene_params="noise_csd")
    assert "tp_s" not in METHODS
    beamforming.register("tp_s", scene_params=("noise_csd",), colour="black")(_zeros)
    assert METHODS["tp_s"].scene_params == ("noise_csd",)


def test_design_list_shows_the_effective_values(capsys):
    """``--list`` prints each method's parameters; with ``--wng`` the value each method
    that has the parameter gets, and the own default it replaces (the oracle's None)."""
    from beamforming.design import main

    assert main(["--list"]) == 0
    lines = {ln.split(" ")[0]: ln for ln in capsys.readouterr().out.splitlines()}
    assert lines["mvdr_oracle"].endswith("noise_csd=None, wng_db=None; per scene: noise_csd")
    assert "(fixed, polynomial)" in lines["rlsfip_1d"]
    assert main(["--list", "--wng", "-10"]) == 0
    lines = {ln.split(" ")[0]: ln for ln in capsys.readouterr().out.splitlines()}
    assert "wng_db=-10.0 (option; own default None)" in lines["mvdr_oracle"]
    assert "wng_db=-10.0 (option; own default -20.0), beamwidth_deg=20.0" in lines["rlsfi_2d"]
    assert lines["das"].endswith("no parameters")
