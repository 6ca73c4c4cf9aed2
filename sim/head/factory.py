"""Every head model from one set of options: the named layouts, :func:`make_head` and the
package's own head models (registered here in :data:`sim.head.registry.HEAD_MODELS`:
``sphere``, ``sofa``, ``freefield``, ``mesh``).

:func:`sim.scene.build_head` (a scenario's ``head`` section) and the ``--head`` option of
``python -m beamforming.design`` (:func:`head_from_spec`) both end here, so a head is
built one way everywhere.

Named layouts (:data:`HEAD_LAYOUTS`):

* ``nao_like``: the invented 12-microphone layout of :data:`sim.head.sphere.DEFAULT_MIC_DEG`
  on a sphere of ``radius_m`` (0.0875 m by default);
* ``ears``: the study's array, the EARS robot head (LOCATA's ``benchmark2``), a sphere
  fitted to the positions in the package data ``sim/data/arrays/locata_benchmark2.csv``
  (:mod:`sim.head.measured`; its README names the source), so it builds in any installed
  copy.

Model ``mesh`` (:class:`sim.head.mesh.MeshHead`, the BEM): ``mesh_path`` is a mesh file
or the name of a shipped mesh (:data:`SHIPPED_MESHES`, made by ``tools/make_meshes.py``);
its microphones are a ``positions_file`` as given (the mesh's frame), or a layout's
sphere positions (``ears``: about the fitted centre, on the fitted sphere; ``nao_like``
or ``mic_directions`` on ``radius_m``), each projected onto the mesh.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

import numpy as np

from sim.geometry import Directions
from sim.head.freefield import FreeFieldArray
from sim.head.measured import measured_head
from sim.head.registry import HeadFacts, HeadOptionError, head_model, register_head_model
from sim.head.sofa import SofaHead
from sim.head.sofa_write import write_sofa
from sim.head.sphere import (
    DEFAULT_RADIUS,
    DEFAULT_SOURCE_DISTANCE,
    RigidSphereHead,
    nao_like_head,
)

__all__ = ["DEFAULT_LAYOUT", "HEAD_LAYOUTS", "SHARED_DATA_DIR", "EARS_POSITIONS",
           "MESH_DIR", "SHIPPED_MESHES", "mesh_file", "layout_head", "default_head",
           "make_head", "head_from_spec", "cli_head"]

#: The reference data beside the repository (read-only, not part of the project; measured
#: HRTFs stay there and are named by path).
SHARED_DATA_DIR = Path(__file__).resolve().parents[3] / "shared" / "data"
#: The study's array: LOCATA benchmark2 (the EARS head), 12 positions in metres, shipped as
#: package data (a path on disk: the package is installed unzipped).
EARS_POSITIONS = Path(str(files("sim") / "data" / "arrays" / "locata_benchmark2.csv"))
#: Named layouts -> their positions file (None: built in).
HEAD_LAYOUTS: dict[str, Path | None] = {"nao_like": None, "ears": EARS_POSITIONS}
#: The named layout of :func:`default_head`.
DEFAULT_LAYOUT = "ears"
#: The meshes shipped in the package (``sim/data/meshes/NAME.stl``, ``tools/make_meshes.py``).
MESH_DIR = Path(__file__).resolve().parents[1] / "data" / "meshes"
SHIPPED_MESHES = ("sphere", "nao_like", "head_torso")


def mesh_file(spec: str | Path) -> Path:
    """The file of a shipped mesh's name (:data:`SHIPPED_MESHES`), else ``spec`` as a path."""
    if str(spec) in SHIPPED_MESHES:
        return MESH_DIR / f"{spec}.stl"
    return Path(spec)


def layout_head(name: str, *, placement: str = "project", radius_m: float | None = None,
                source_distance: float | None = DEFAULT_SOURCE_DISTANCE) -> RigidSphereHead:
    """The rigid-sphere head of a named layout (:data:`HEAD_LAYOUTS`).

    ``radius_m``: the sphere radius of ``nao_like`` (default 0.0875 m); for a measured
    layout it replaces the fitted radius (default: fitted). ``placement`` only matters
    for a measured layout (:mod:`sim.head.measured`)."""
    if name not in HEAD_LAYOUTS:
        raise ValueError(f"unknown head layout {name!r} (known: {', '.join(HEAD_LAYOUTS)})")
    path = HEAD_LAYOUTS[name]
    if path is None:
        return nao_like_head(DEFAULT_RADIUS if radius_m is None else radius_m,
                             source_distance)
    return measured_head(path, placement=placement, radius_m=radius_m,
                         source_distance=source_distance, name=name)


def default_head() -> RigidSphereHead:
    """The default head: the named layout :data:`DEFAULT_LAYOUT` of :data:`HEAD_LAYOUTS`
    (``ears``: the study's array, a sphere fitted to the EARS head's positions; its
    frontmost, reference microphone is index 1, LOCATA's microphone 2). The old default
    is :func:`~sim.head.sphere.nao_like_head`.

    Raises ValueError (one line naming the positions file) where the layout's file is
    absent or unreadable."""
    try:
        return layout_head(DEFAULT_LAYOUT)
    except ValueError as exc:
        raise ValueError(f"the default head (layout {DEFAULT_LAYOUT}): "
                         f"{str(exc).splitlines()[0]}; build nao_like_head() or give "
                         f"head.layout: nao_like instead") from None


def make_head(model: str = "sphere", *, layout: str | None = None,
              positions_file: str | Path | None = None, placement: str = "project",
              radius_m: float | None = None, mic_directions: Directions | None = None,
              design_distance_m: float | None = DEFAULT_SOURCE_DISTANCE,
              sofa_path: str | Path | None = None, sofa_interpolation: str = "nearest",
              fs: float = 16000, mesh_path: str | Path | None = None,
              params: dict | None = None):
    """A head model of :data:`sim.head.registry.HEAD_MODELS`, built by its registered
    builder from the options it reads (the others are ignored).

    Parameters
    ----------
    model : str
        A registered head model: the package's ``sphere`` (rigid sphere), ``freefield``
        (the sphere's microphone positions without the sphere), ``sofa`` (measured
        HRTFs), ``mesh`` (the BEM), or a plugin's.
    layout : str, optional
        A named layout (:data:`HEAD_LAYOUTS`).
    positions_file : str or Path, optional
        A positions CSV (:func:`sim.head.measured.read_positions`): a fitted sphere.
    placement : {"project", "exact"}
        Microphones off the fitted sphere (:mod:`sim.head.measured`).
    radius_m : float, optional
        Sphere radius, m (default: 0.0875 for the invented layouts, fitted otherwise).
    mic_directions : Directions, optional
        Microphone directions on a sphere of ``radius_m`` (instead of a layout).
    design_distance_m : float or None
        Default source distance of the transfer functions, m (None: plane waves).
    sofa_path, sofa_interpolation, fs
        The SOFA head (model ``sofa``): file, interpolation, sampling rate in Hz.
    mesh_path : str or Path, optional
        The mesh of model ``mesh`` (a file, or a name of :data:`SHIPPED_MESHES`).
    params : dict, optional
        The model's own parameters (a plugin model's; the package's take none).

    Returns
    -------
    HeadModel
        RigidSphereHead, FreeFieldArray, SofaHead, MeshHead or a plugin's head.
    """
    entry = head_model(model)
    options = dict(layout=layout, positions_file=positions_file, placement=placement,
                   radius_m=radius_m, mic_directions=mic_directions,
                   design_distance_m=design_distance_m, sofa_path=sofa_path,
                   sofa_interpolation=sofa_interpolation, mesh_path=mesh_path)
    return entry.call(entry.build, options, fs, params)


# --- the package's own head models --------------------------------------------------

def _microphone_keys(layout, positions_file, mic_directions) -> list[str]:
    given = [k for k, v in (("layout", layout), ("positions_file", positions_file),
                            ("mic_directions", mic_directions)) if v is not None]
    if len(given) > 1:
        raise HeadOptionError(given[1], f"give one of layout, positions_file, "
                              f"mic_directions (got {', '.join(given)})")
    return given


def _sphere_of(layout, positions_file, placement, radius_m, mic_directions,
               design_distance_m) -> RigidSphereHead:
    """The rigid sphere of a layout, a positions file or microphone directions."""
    _microphone_keys(layout, positions_file, mic_directions)
    try:
        if positions_file is not None:
            return measured_head(positions_file, placement=placement or "project",
                                 radius_m=radius_m, source_distance=design_distance_m)
        if mic_directions is not None:
            return RigidSphereHead(DEFAULT_RADIUS if radius_m is None else radius_m,
                                   mic_directions, design_distance_m,
                                   layout="mic_directions_deg")
        return layout_head(layout or "nao_like", placement=placement or "project",
                           radius_m=radius_m, source_distance=design_distance_m)
    except HeadOptionError:
        raise
    except ValueError as exc:
        key = "positions_file" if positions_file is not None else (
            "mic_directions" if mic_directions is not None else "layout")
        raise HeadOptionError(key, str(exc).splitlines()[0]) from None


def _mic_source(layout, positions_file, mic_directions) -> str:
    if positions_file is not None:
        return "positions_file"
    if mic_directions is not None:
        return "mic_directions_deg"
    return f"layout {layout!r}" if layout is not None else "the default layout"


def _sphere_facts(*, layout=None, positions_file=None, placement=None, radius_m=None,
                  mic_directions=None, design_distance_m=None) -> HeadFacts:
    """The microphone count and radius of ``sphere`` and ``freefield`` (the sphere built
    for plane waves: a scenario checks ``design_distance_m`` against the radius)."""
    sphere = _sphere_of(layout, positions_file, placement, radius_m, mic_directions, None)
    return HeadFacts(sphere.n_mics, sphere.radius,
                     _mic_source(layout, positions_file, mic_directions))


@register_head_model("sphere", description="a rigid sphere with the microphones on its "
                     "surface (the series solution): a named layout, a fitted positions "
                     "file or microphone directions", probe=_sphere_facts)
def _sphere(*, layout=None, positions_file=None, placement=None, radius_m=None,
            mic_directions=None, design_distance_m=DEFAULT_SOURCE_DISTANCE):
    return _sphere_of(layout, positions_file, placement, radius_m, mic_directions,
                      design_distance_m)


def _sofa_example(folder) -> dict:
    from sim.geometry import fibonacci_grid

    path = Path(folder) / "example_head.sofa"
    four = nao_like_head().mic_directions[:4]
    write_sofa(RigidSphereHead(mic_directions=four), path, fibonacci_grid(64),
               fs=16000, n_taps=64)
    return {"sofa_path": path}


def _sofa_probe(*, sofa_path=None, sofa_interpolation=None, fs=16000) -> HeadFacts:
    try:
        import sofar

        data = sofar.read_sofa(str(sofa_path), verify=False, verbose=False)
        n = int(np.asarray(data.Data_IR).shape[1])
    except Exception as exc:  # noqa: BLE001 (any unreadable file: one line)
        raise HeadOptionError("sofa_path", f"cannot read SOFA file {sofa_path}: "
                              f"{str(exc).splitlines()[0] if str(exc) else exc!r}") from None
    return HeadFacts(n, None, "the SOFA file")


@register_head_model("sofa", description="measured head-related transfer functions from "
                     "a SOFA file (its own microphones)",
                     required={"sofa_path": ""}, probe=_sofa_probe, example=_sofa_example)
def _sofa(*, sofa_path=None, sofa_interpolation=None, fs=16000):
    return SofaHead(sofa_path, fs=fs, interpolation=sofa_interpolation or "nearest")


@register_head_model("freefield", description="the microphones of a sphere's layout in "
                     "free field (no head: pure delays and distance)",
                     probe=_sphere_facts)
def _freefield(*, layout=None, positions_file=None, placement=None, radius_m=None,
               mic_directions=None, design_distance_m=DEFAULT_SOURCE_DISTANCE):
    sphere = _sphere_of(layout, positions_file, placement, radius_m, mic_directions,
                        design_distance_m)
    return FreeFieldArray(sphere.mic_positions_m, source_distance=design_distance_m,
                          layout=sphere.layout)


def _mesh_example(folder) -> dict:
    # four microphones on the shipped 58.2 mm sphere mesh (a coarse, quick BEM)
    return {"mesh_path": "sphere", "radius_m": 0.0582,
            "mic_directions": Directions.from_degrees([90, 180, 0, 270], [90, 90, 45, 120])}


@register_head_model("mesh", description="a head of any shape from a closed surface mesh "
                     "(the BEM), the microphones projected onto it",
                     required={"mesh_path": f"a mesh file or one of "
                               f"{', '.join(SHIPPED_MESHES)}"}, example=_mesh_example)
def _mesh(*, mesh_path=None, layout=None, positions_file=None, placement=None,
          radius_m=None, mic_directions=None, design_distance_m=DEFAULT_SOURCE_DISTANCE):
    """Model ``mesh``: the BEM head of ``mesh_path`` with the given microphones."""
    from sim.head.mesh import MeshHead

    if mesh_path is None:
        raise HeadOptionError("mesh_path", "head model 'mesh' needs mesh_path (a mesh file "
                              f"or one of {', '.join(SHIPPED_MESHES)})")
    given = _microphone_keys(layout, positions_file, mic_directions)
    if positions_file is not None:
        from sim.head.measured import read_positions

        try:
            pos = read_positions(positions_file).positions_m
        except ValueError as exc:
            raise HeadOptionError("positions_file", str(exc).splitlines()[0]) from None
    else:
        pos = _sphere_of(layout, None, placement, radius_m, mic_directions,
                         DEFAULT_SOURCE_DISTANCE).mic_positions_m
    path = mesh_file(mesh_path)
    try:
        return MeshHead(path, pos, source_distance=design_distance_m,
                        name=str(mesh_path) if str(mesh_path) in SHIPPED_MESHES
                        else path.name)
    except ValueError as exc:
        msg = str(exc).splitlines()[0]
        key = "mesh_path" if "mesh" in msg.split(":")[0] or not given else given[0]
        raise HeadOptionError(key, msg) from None


def head_from_spec(spec: str, fs: float = 16000):
    """A head from a command-line spec: ``default`` (:func:`sim.head.default_head`),
    ``layout:NAME``, ``positions:PATH[:exact]``, ``freefield:NAME``, ``sofa:PATH`` or
    ``mesh:MESH`` (a mesh file or a shipped mesh, :data:`SHIPPED_MESHES`, with the
    default layout's microphones projected onto it: the BEM head)."""
    kind, _, rest = spec.partition(":")
    if spec == "default":
        return default_head()
    if kind == "layout" and rest:
        return make_head(layout=rest)
    if kind == "freefield" and rest:
        return make_head("freefield", layout=rest)
    if kind == "positions" and rest:
        path, sep, place = rest.rpartition(":")
        if sep and place in ("project", "exact"):
            return make_head(positions_file=path, placement=place)
        return make_head(positions_file=rest)
    if kind == "sofa" and rest:
        return make_head("sofa", sofa_path=rest, fs=fs)
    if kind == "mesh" and rest:
        return make_head("mesh", mesh_path=rest, layout=DEFAULT_LAYOUT)
    raise ValueError(f"a head is 'default', 'layout:NAME' ({', '.join(HEAD_LAYOUTS)}), "
                     f"'freefield:NAME', 'positions:PATH[:exact]', 'sofa:PATH' or "
                     f"'mesh:MESH' ({', '.join(SHIPPED_MESHES)} or a file) (got {spec!r})")


def cli_head(spec: str, fs: float = 16000):
    """:func:`head_from_spec` for a ``--head`` option: its ValueError names the option."""
    try:
        return head_from_spec(spec, fs)
    except ValueError as exc:
        raise ValueError(f"--head {spec}: {str(exc).splitlines()[0]}") from None
