"""``head: {model: mesh, ...}`` in a scenario: built (mesh checked, microphones
projected) at load time, one line per problem, the cache key without a BEM solve."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from sim.cache import canonical, head_fingerprint
from sim.head.mesh import MeshHead
from sim.scenario import ScenarioError, parse_scenario
from sim.scene import build_head

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "scenarios" / "two_speaker.yaml"


def study(**head) -> dict:
    d = yaml.safe_load(SHIPPED.read_text())
    d["head"] = {k: v for k, v in d["head"].items() if k in ("position_m", "yaw_deg")}
    d["head"].update(head)
    return d


def test_shipped_mesh_with_directions_builds_without_solving():
    dirs = [[90, 90], [180, 90], [0, 45], [270, 120]]
    sc = parse_scenario(study(model="mesh", mesh_path="sphere", mic_directions_deg=dirs,
                              radius_m=0.0582, mesh_table_step_deg=None), source="x.yaml")
    head = build_head(sc)
    assert isinstance(head, MeshHead) and head.n_mics == 4
    assert np.all(head.mics.displacement_m < 1e-3)
    canonical({"head": head})                           # the cache key: no solve
    assert head_fingerprint(head) == head.content_fingerprint()


def test_study_head_ears_on_nao_like():
    sc = parse_scenario(study(model="mesh", mesh_path="nao_like", layout="ears",
                              mesh_table_step_deg=None), source="x.yaml")
    head = build_head(sc)
    assert head.n_mics == 12 and head.mics.displacement_m.max() < 0.005
    assert sc.head.radius_m == pytest.approx(head.radius)


@pytest.mark.parametrize("head, field, words", [
    (dict(model="mesh"), "mesh_path", "required for model 'mesh'"),
    (dict(model="mesh", mesh_path="no_such.stl"), "mesh_path", "file not found"),
    (dict(model="sphere", mesh_path="sphere"), "mesh_path", "only used with model 'mesh'"),
    (dict(model="mesh", mesh_path="sphere", mic_directions_deg=[[90, 90]]),
     "mic_directions_deg", "microphone 0"),   # on 0.0875 m: 29 mm off the 58.2 mm sphere
    (dict(model="sphere", mesh_table_step_deg=10), "mesh_table_step_deg",
     "only used with model 'mesh'"),
    (dict(model="mesh", mesh_path="sphere", layout="ears", mesh_table_step_deg=7),
     "mesh_table_step_deg", "must divide 180"),
])
def test_mesh_head_problems_are_one_line(head, field, words):
    with pytest.raises(ScenarioError) as e:
        parse_scenario(study(**head), source="x.yaml")
    msg = str(e.value)
    line = [ln for ln in msg.splitlines() if field in ln]
    assert line and words in line[0], msg


def _fake_densities(vertices, faces, mic_triangle, mic_bary, freq_hz, c):
    """A stand-in for the bempp solve (the table's plumbing, not the physics)."""
    return np.full((len(vertices), len(mic_triangle)), 1e-4 + 0j)


def test_the_runners_get_the_tabulated_head(tmp_path, monkeypatch):
    """By default a scenario's mesh head is tabulated on the 5 deg grid (once; the
    second build reads the cache), and the table serves the room's arbitrary directions
    and distances."""
    from sim.geometry import Directions, sphere_grid
    from sim.head.tabulated import TabulatedHead

    monkeypatch.setattr("sim.head.mesh.solve_densities", _fake_densities)
    monkeypatch.setenv("HEADROOM_CACHE", str(tmp_path))
    sc = parse_scenario(study(model="mesh", mesh_path="sphere", layout="ears",
                              mesh_table_step_deg=30), source="x.yaml")
    head = build_head(sc)
    assert isinstance(head, TabulatedHead) and head.directions.n == sphere_grid(30).n
    assert head.n_mics == 12 and "tabulated on 62 directions" in head.describe()
    h = head.transfer([0.0, 1000.0], Directions.from_degrees([33.0], [71.0]), distance=2.7)
    assert h.shape == (2, 1, 12) and np.all(np.isfinite(h))
    monkeypatch.setattr("sim.head.mesh.solve_densities", None)    # a solve would fail
    again = build_head(sc)
    assert np.array_equal(again.grid.hrirs, head.grid.hrirs)
