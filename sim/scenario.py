"""Scenario files: a pydantic schema for the YAML that describes a simulation.

A scenario says which head (and microphones), which room, which sources and speech,
and which beamformer designs and metrics a run uses. :func:`load_scenario` reads a
YAML file and validates it completely before any acoustic work is done; every problem
is reported as one line ``<file>: <field path>: <what is wrong>`` in a single
:class:`ScenarioError` (a ``ValueError``), never as a raw pydantic or YAML traceback.

Units: degrees in ``*_deg`` names, metres in ``*_m``, seconds in ``*_s``, decibels in
``*_db``; fs in Hz. Every section forbids unknown keys. ``scenarios/README.md`` is the
reference of every field; :meth:`Scenario.scenes` expands a scenario into the
:class:`SceneSpec` list that :mod:`sim.scene` renders.

Geometry follows :mod:`sim.geometry`: azimuth from +x towards +y, theta the polar
angle from +z (90 = horizontal), the head frame faces +y, and the head orientation
``yaw/pitch/roll`` gives ``R = rotation_matrix(yaw, pitch, roll)`` (head frame ->
room frame), so yaw 0 faces +y in the room.
"""

from __future__ import annotations

import dataclasses
import math
import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from types import UnionType
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from sim.geometry import SPEED_OF_SOUND, Directions, rotation_matrix
from sim.speech import builtin_voices, speech_files

__all__ = [
    "ScenarioError", "Scenario", "RoomConfig", "HeadConfig", "MismatchConfig",
    "SourceConfig", "DirectivityConfig", "DIRECTIVITY_PATTERNS", "SpeechConfig", "StudyConfig",
    "BeamformerConfig",
    "Distribution", "MonteCarloConfig", "MCTargetConfig", "MCInterferersConfig", "MCRoomConfig",
    "SceneSource", "SceneSpec", "load_scenario", "parse_scenario", "derive_seed",
    "WALLS", "OCTAVE_BANDS_HZ", "SOURCE_WALL_MARGIN_M", "CLEARANCE_M", "MIN_ABSORPTION", "DEFAULT_HEAD_RADIUS_M",
]

#: Wall names of a shoebox room (pyroomacoustics' names): west x = 0, east x = Lx,
#: south y = 0, north y = Ly, floor z = 0, ceiling z = Lz.
WALLS = ("west", "east", "south", "north", "floor", "ceiling")
#: Centre frequencies of per-octave-band coefficient lists (pyroomacoustics' bands);
#: a list of k values gives the first k bands.
OCTAVE_BANDS_HZ = (125, 250, 500, 1000, 2000, 4000, 8000)
#: A source must be at least this far from every wall of a shoebox room.
SOURCE_WALL_MARGIN_M = 0.05
#: Extra clearance (besides the head radius) of the head from the walls and of a
#: source from the head centre (``sim.room.HeadRoom`` requires the same 0.01 m).
CLEARANCE_M = 0.01
#: Smallest mean absorption a T60 may need (``sim.room.HeadRoom``'s limit): longer
#: reverberation than Sabine's T60 at absorption 0.01 is refused.
MIN_ABSORPTION = 0.01
#: Radius of the default rigid-sphere head (``sim.head.sphere.default_head``).
DEFAULT_HEAD_RADIUS_M = 0.0875
#: Source distance of the head transfer functions given to the beamformer design, m.
DEFAULT_SOURCE_DISTANCE_M = 1.1
#: 24 ln(10) / c: Sabine's constant, s/m.
_SABINE = 24.0 * math.log(10.0) / SPEED_OF_SOUND
_METRICS = ("fwsegsnr", "si_sdr", "pesq", "stoi")
#: Source directivity patterns (``sim.room.DIRECTIVITY_PATTERNS``: g = a + (1 - a) cos).
DIRECTIVITY_PATTERNS = ("omni", "subcardioid", "cardioid", "hypercardioid")
_Pattern = Literal["omni", "subcardioid", "cardioid", "hypercardioid"]


# --------------------------------------------------------------------------- errors
class ScenarioError(ValueError):
    """An invalid scenario. ``str(err)`` has one line per problem.

    Attributes
    ----------
    problems : list of (str, str)
        ``(field path, message)`` pairs, e.g. ``("room.t60_s", "must be > 0 s (got -1)")``.
    source : str
        The scenario file (or ``"<dict>"``).
    """

    def __init__(self, problems, source: str = "<scenario>"):
        self.problems = [(str(p), str(m)) for p, m in problems]
        self.source = str(source)
        lines = [f"{self.source}: {p}: {m}" if p else f"{self.source}: {m}"
                 for p, m in self.problems]
        super().__init__("\n".join(lines) if lines else f"{self.source}: invalid scenario")


class _Problems(ValueError):
    """Raised inside validators: problems at locations relative to the model."""

    def __init__(self, items):
        self.items = [(tuple(loc), msg) for loc, msg in items]
        super().__init__("; ".join(m for _, m in self.items))


def _fmt_loc(loc) -> str:
    out = ""
    for p in loc:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out


def _unit(loc) -> str:
    for p in reversed(loc):
        if isinstance(p, str):
            for suffix, unit in (("_m", " m"), ("_s", " s"), ("_deg", " deg"),
                                 ("_db", " dB"), ("_hz", " Hz")):
                if p.endswith(suffix):
                    return unit
            return " Hz" if p == "fs" else ""
    return ""


def _short(x, n: int = 60) -> str:
    s = repr(x)
    return s if len(s) <= n else s[: n - 3] + "..."


_TYPE_NAMES = {
    "float_type": "a number", "int_type": "an integer", "string_type": "a string",
    "bool_type": "true or false", "list_type": "a list", "dict_type": "a mapping",
    "model_type": "a mapping (a section of key: value pairs)", "int_from_float":
    "an integer", "float_parsing": "a number", "int_parsing": "an integer",
    "finite_number": "a finite number",
}


def _allowed_keys(loc) -> list[str] | None:
    """The keys of the section at ``loc`` (walking the schema), or None."""
    cur: Any = Scenario
    for p in loc:
        if isinstance(p, int):
            continue
        if not (isinstance(cur, type) and issubclass(cur, BaseModel)) or p not in cur.model_fields:
            return None
        cur = _unwrap(cur.model_fields[p].annotation)
    if isinstance(cur, type) and issubclass(cur, BaseModel):
        return list(cur.model_fields)
    return None


def _unwrap(ann):
    while True:
        origin = get_origin(ann)
        if origin in (Union, UnionType):
            args = [a for a in get_args(ann) if a is not type(None)]
            models = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
            ann = models[0] if models else args[0]
        elif origin is list:
            ann = get_args(ann)[0]
        else:
            return ann


def _translate(err: dict) -> list[tuple[str, str]]:
    """One pydantic error dict -> [(path, message)]."""
    loc = tuple(err.get("loc", ()))
    typ = err.get("type", "")
    ctx = err.get("ctx") or {}
    inp = err.get("input")
    unit = _unit(loc)
    if typ == "value_error" and isinstance(ctx.get("error"), _Problems):
        return [(_fmt_loc(loc + sub), msg) for sub, msg in ctx["error"].items]
    path = _fmt_loc(loc)
    if typ in ("value_error", "assertion_error"):
        msg = str(ctx.get("error", err.get("msg", "")))
    elif typ == "missing":
        msg = "required field is missing"
    elif typ == "extra_forbidden":
        allowed = _allowed_keys(loc[:-1])
        msg = "unknown key" + (f" (allowed: {', '.join(allowed)})" if allowed else "")
    elif typ in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
              "less_than_equal": "<="}[typ]
        bound = next(iter(ctx.values())) if ctx else "?"
        bound = f"{bound:g}" if isinstance(bound, (int, float)) else bound
        msg = f"must be {op} {bound}{unit} (got {_short(inp)})"
    elif typ == "literal_error":
        msg = f"must be one of {ctx.get('expected')} (got {_short(inp)})"
    elif typ in _TYPE_NAMES:
        msg = f"must be {_TYPE_NAMES[typ]} (got {type(inp).__name__} {_short(inp)})"
    elif typ in ("too_short", "too_long"):
        msg = (f"{err.get('msg', 'wrong length')} (got {_short(inp)})")
    else:
        msg = str(err.get("msg", typ))
    return [(path, msg)]


def _wrap(exc: ValidationError, source: str) -> ScenarioError:
    problems: list[tuple[str, str]] = []
    for e in exc.errors():
        for item in _translate(e):
            if item not in problems:
                problems.append(item)
    return ScenarioError(problems, source)


# --------------------------------------------------------------------------- helpers
class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, validate_default=True,
                              frozen=True)


def _base_dir(info: ValidationInfo) -> Path:
    ctx = info.context or {}
    return Path(ctx.get("base_dir") or os.getcwd())


def _resolve(path: str, info: ValidationInfo) -> str:
    p = Path(os.path.expanduser(path))
    if not p.is_absolute():
        p = _base_dir(info) / p
    return str(p)


def _finite(v: float) -> float:
    if not math.isfinite(v):
        raise ValueError(f"must be a finite number (got {v!r})")
    return v


def derive_seed(seed: int, *keys) -> int:
    """A deterministic 32-bit seed from ``seed`` and string/int keys (stable across
    processes, unlike ``hash``)."""
    words = [int(seed) & 0xFFFFFFFF]
    for k in keys:
        words.append(zlib.crc32(str(k).encode()) if not isinstance(k, int) else k & 0xFFFFFFFF)
    return int(np.random.SeedSequence(words).generate_state(1)[0])


def _material_table() -> dict[str, list[float]]:
    import pyroomacoustics as pra  # lazy: slow import, only for named materials
    out = {}
    for category in pra.materials_data["absorption"].values():
        for name, entry in category.items():
            out[name] = list(entry["coeffs"])
    return out


def _check_absorption_value(v, where: tuple) -> tuple[Any, list]:
    """Validate one absorption value (float | material name | band list)."""
    if isinstance(v, bool):
        return v, [(where, f"must be a number, material name or band list (got {v!r})")]
    if isinstance(v, (int, float)):
        if not (math.isfinite(v) and 0.0 <= v <= 1.0):
            return v, [(where, f"absorption coefficient must lie in [0, 1] (got {v!r})")]
        return float(v), []
    if isinstance(v, str):
        table = _material_table()
        if v not in table:
            close = [k for k in table if v.lower() in k.lower() or k.lower() in v.lower()]
            hint = f"; close matches: {', '.join(sorted(close)[:8])}" if close else ""
            return v, [(where, f"unknown pyroomacoustics material {v!r} (see "
                        f"pyroomacoustics.materials_data['absorption']{hint})")]
        return v, []
    if isinstance(v, list):
        if not 1 <= len(v) <= len(OCTAVE_BANDS_HZ):
            return v, [(where, f"per-octave-band list must have 1..{len(OCTAVE_BANDS_HZ)} "
                        f"values for bands {list(OCTAVE_BANDS_HZ)} Hz (got {len(v)})")]
        bad = [x for x in v if isinstance(x, bool) or not isinstance(x, (int, float))
               or not math.isfinite(x) or not 0.0 <= x <= 1.0]
        if bad:
            return v, [(where, f"per-band absorption coefficients must be numbers in "
                        f"[0, 1] (got {_short(v)})")]
        return [float(x) for x in v], []
    return v, [(where, "must be a number in [0, 1], a pyroomacoustics material name, a "
                f"per-octave-band list, or a per-wall mapping (got {type(v).__name__})")]


def _mean_absorption(v) -> float:
    if isinstance(v, float):
        return v
    if isinstance(v, str):
        return float(np.mean(_material_table()[v]))
    return float(np.mean(v))


def _shoebox_volume_area(dims) -> tuple[float, float, dict[str, float]]:
    lx, ly, lz = dims
    areas = {"west": ly * lz, "east": ly * lz, "south": lx * lz, "north": lx * lz,
             "floor": lx * ly, "ceiling": lx * ly}
    return lx * ly * lz, sum(areas.values()), areas


def _existing_file(v, info: ValidationInfo, what: str) -> str | None:
    """``v`` resolved against the scenario's folder; a ValueError if no such file."""
    if v is None:
        return v
    p = _resolve(v, info)
    if not Path(p).is_file():
        raise ValueError(f"{what} file not found: {p}")
    return p


def _speech_check(spec: str) -> str | None:
    """None if ``spec`` resolves to speech files, else a one-line message."""
    try:
        files = speech_files(spec)
    except (ValueError, OSError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        extra = (f" (built-in voices: {', '.join(builtin_voices())})"
                 if spec.startswith("builtin:") and "voices" not in msg else "")
        return f"speech {spec!r} cannot be used: {msg}{extra}"
    if not files:
        return f"speech {spec!r} matches no audio files"
    return None


def _resolve_speech(spec: str, info: ValidationInfo) -> str:
    spec = spec.strip()
    if not spec:
        raise ValueError("must not be empty (use 'builtin:<voice>', a directory or a glob)")
    if spec.startswith("builtin:"):
        return spec
    return _resolve(spec, info)


# --------------------------------------------------------------------------- sections
class RoomConfig(_Section):
    """The room: a shoebox (``dimensions_m``) or a mesh, and its absorption."""

    dimensions_m: list[float] | None = Field(None, description="[Lx, Ly, Lz], m")
    mesh: str | None = Field(None, description="room mesh file (trimesh-readable)")
    t60_s: float | None = Field(None, gt=0)
    absorption: Any = None
    scattering: float | None = Field(None, ge=0, le=1)
    mode: Literal["hybrid", "ism", "anechoic"] = "hybrid"
    max_order: int | None = Field(None, ge=0)
    air_absorption: bool = False

    @field_validator("dimensions_m")
    @classmethod
    def _dims(cls, v):
        if v is None:
            return v
        if len(v) != 3:
            raise _Problems([((), f"must be [Lx, Ly, Lz] (3 values in m), got {len(v)} values")])
        bad = [(i, x) for i, x in enumerate(v) if not (math.isfinite(x) and x > 0)]
        if bad:
            raise _Problems([((i,), f"must be > 0 m (got {x!r})") for i, x in bad])
        return [float(x) for x in v]

    @field_validator("t60_s")
    @classmethod
    def _t60(cls, v):
        return None if v is None else _finite(v)

    @field_validator("mesh")
    @classmethod
    def _mesh(cls, v, info: ValidationInfo):
        return _existing_file(v, info, "mesh")

    @field_validator("absorption")
    @classmethod
    def _absorption(cls, v):
        if v is None:
            return v
        if isinstance(v, dict):
            problems, out = [], {}
            for k, x in v.items():
                if k not in WALLS + ("default",):
                    problems.append(((str(k),), f"unknown wall (allowed: {', '.join(WALLS)}, "
                                     "default)"))
                    continue
                out[k], p = _check_absorption_value(x, (k,))
                problems += p
            missing = [w for w in WALLS if w not in v]
            if not problems and missing and "default" not in v:
                problems.append(((), f"per-wall absorption is missing {', '.join(missing)} "
                                 "(give every wall or a 'default')"))
            if problems:
                raise _Problems(problems)
            default = out.pop("default", None)
            return {w: out.get(w, default) for w in WALLS}
        val, problems = _check_absorption_value(v, ())
        if problems:
            raise _Problems(problems)
        return val

    @model_validator(mode="after")
    def _cross(self):
        problems = []
        if (self.dimensions_m is None) == (self.mesh is None):
            problems.append(((), "give exactly one of 'dimensions_m' (shoebox) or 'mesh'"))
        if self.t60_s is not None and self.absorption is not None:
            problems.append(((), "give either 't60_s' or 'absorption', not both"))
        elif self.t60_s is None and self.absorption is None and self.mode != "anechoic":
            problems.append(((), f"mode {self.mode!r} needs 't60_s' or 'absorption'"))
        if isinstance(self.absorption, dict) and self.mesh is not None:
            problems.append((("absorption",), "per-wall absorption needs a shoebox room "
                             "(dimensions_m); give one value for a mesh"))
        if problems:
            raise _Problems(problems)
        if self.mode != "anechoic":
            va = self.volume_area()
            if va is not None and self.t60_s is not None:
                v, s = va
                sabine = _SABINE * v / (s * self.t60_s)
                eyring = 1.0 - math.exp(-sabine)
                if not MIN_ABSORPTION <= sabine <= 1.0:
                    problems.append((("t60_s",), (
                        f"T60 {self.t60_s:g} s is not reachable in this room (V = {v:.3g} m^3, "
                        f"S = {s:.3g} m^2): Sabine needs mean absorption {sabine:.3g} (must be "
                        f"in [{MIN_ABSORPTION:g}, 1]; Eyring: {eyring:.3g}); reachable: "
                        f"{_SABINE * v / s:.3g} s <= T60 <= {_SABINE * v / s / MIN_ABSORPTION:.3g}"
                        " s")))
            elif self.absorption is not None and self.mode != "anechoic":
                vals = (list(self.absorption.values()) if isinstance(self.absorption, dict)
                        else [self.absorption])
                if max(_mean_absorption(x) for x in vals) <= 0.0:
                    problems.append((("absorption",), "all walls are perfectly reflecting "
                                     "(absorption 0): the reverberation never decays"))
        if problems:
            raise _Problems(problems)
        return self

    def volume_area(self) -> tuple[float, float] | None:
        """Volume (m^3) and surface (m^2) of the room, or None if unknown."""
        if self.dimensions_m is not None:
            v, s, _ = _shoebox_volume_area(self.dimensions_m)
            return v, s
        if self.mesh is not None:
            m = _load_mesh(self.mesh)
            if m.is_watertight and m.volume > 0:
                return float(abs(m.volume)), float(m.area)
        return None


def _load_mesh(path: str):
    import trimesh
    try:
        m = trimesh.load(path, force="mesh")
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"cannot read mesh {path}: {exc}") from None
    return m


class MismatchConfig(_Section):
    """Random per-microphone gain and phase errors (seeded by the scenario seed)."""

    gain_db_std: float = Field(0.0, ge=0)
    phase_deg_std: float = Field(0.0, ge=0)


class HeadConfig(_Section):
    """The head (or free-field array) carrying the microphones."""

    model: Literal["sphere", "sofa", "freefield"] = "sphere"
    sofa_path: str | None = None
    sofa_interpolation: Literal["nearest", "spherical_harmonics"] = "nearest"
    radius_m: float = Field(DEFAULT_HEAD_RADIUS_M, gt=0)
    # The study designed its beamformers from HRTFs measured at 1.1 m; the room
    # simulation always uses each arrival's own distance instead.
    design_distance_m: float | None = Field(DEFAULT_SOURCE_DISTANCE_M, gt=0)
    mic_directions_deg: list[list[float]] | None = None
    n_mics: int | None = Field(None, ge=1)
    position_m: list[float]
    yaw_deg: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    self_noise_snr_db: float | None = None
    mismatch: MismatchConfig | None = None

    @field_validator("radius_m", "design_distance_m", "yaw_deg", "pitch_deg", "roll_deg",
                     "self_noise_snr_db")
    @classmethod
    def _fin(cls, v):
        return None if v is None else _finite(v)

    @field_validator("position_m")
    @classmethod
    def _pos(cls, v):
        return _point(v)

    @field_validator("sofa_path")
    @classmethod
    def _sofa(cls, v, info: ValidationInfo):
        return _existing_file(v, info, "SOFA")

    @field_validator("mic_directions_deg")
    @classmethod
    def _mics(cls, v):
        if v is None:
            return v
        if not v:
            raise ValueError("must list at least one [azimuth_deg, theta_deg] pair")
        problems = []
        for i, pair in enumerate(v):
            if len(pair) != 2 or not all(math.isfinite(x) for x in pair):
                problems.append(((i,), f"must be [azimuth_deg, theta_deg] (got {_short(pair)})"))
            elif not 0.0 <= pair[1] <= 180.0:
                problems.append(((i, 1), f"theta must lie in [0, 180] deg (got {pair[1]!r})"))
        if problems:
            raise _Problems(problems)
        return [[float(a), float(t)] for a, t in v]

    @model_validator(mode="after")
    def _cross(self):
        problems = []
        if self.model == "sofa":
            if self.sofa_path is None:
                problems.append((("sofa_path",), "required for model 'sofa'"))
            if self.mic_directions_deg is not None:
                problems.append((("mic_directions_deg",), "a SOFA head defines its own "
                                 "microphones; remove mic_directions_deg"))
            if self.sofa_path is not None and self.n_mics is not None:
                n = _sofa_receivers(self.sofa_path)
                if isinstance(n, str):
                    problems.append((("sofa_path",), n))
                elif n != self.n_mics:
                    problems.append((("n_mics",), f"is {self.n_mics} but the SOFA file has "
                                     f"{n} receivers"))
        else:
            if self.sofa_path is not None:
                problems.append((("sofa_path",), f"only used with model 'sofa' (model is "
                                 f"{self.model!r})"))
            if (self.design_distance_m is not None
                    and self.design_distance_m <= self.radius_m):
                problems.append((("design_distance_m",), f"must exceed radius_m = "
                                 f"{self.radius_m:g} m (got {self.design_distance_m:g} m)"))
            n = len(self.mic_directions_deg) if self.mic_directions_deg else 12
            if self.n_mics is not None and self.n_mics != n:
                what = ("mic_directions_deg lists" if self.mic_directions_deg
                        else "the default layout has")
                problems.append((("n_mics",), f"is {self.n_mics} but {what} {n} microphones"))
        if problems:
            raise _Problems(problems)
        return self

    @property
    def rotation(self) -> np.ndarray:
        """Head frame -> room frame rotation, (3, 3)."""
        return rotation_matrix(math.radians(self.yaw_deg), math.radians(self.pitch_deg),
                               math.radians(self.roll_deg))

    @property
    def mic_directions(self) -> Directions | None:
        """The layout override as :class:`Directions`, or None for the default."""
        if self.mic_directions_deg is None:
            return None
        a = np.asarray(self.mic_directions_deg)
        return Directions.from_degrees(a[:, 0], a[:, 1])


def _sofa_receivers(path: str) -> int | str:
    try:
        import sofar
        s = sofar.read_sofa(path, verify=False, verbose=False)
        return int(np.asarray(s.Data_IR).shape[1])
    except Exception as exc:  # noqa: BLE001
        return f"cannot read SOFA file {path}: {exc}"


def _point(v):
    if len(v) != 3:
        raise ValueError(f"must be [x, y, z] (3 values in m), got {len(v)} values")
    bad = [(i, x) for i, x in enumerate(v) if not math.isfinite(x)]
    if bad:
        raise _Problems([((i,), f"must be a finite number (got {x!r})") for i, x in bad])
    return [float(x) for x in v]


class DirectivityConfig(_Section):
    """A source's first-order pattern and where it points (room frame)."""

    pattern: _Pattern = "omni"
    facing: Any = "head"

    @field_validator("facing")
    @classmethod
    def _facing(cls, v):
        msg = ("must be 'head' (pointing from the source at the head centre) or "
               "[azimuth_deg, theta_deg] in the room frame")
        if isinstance(v, str):
            if v != "head":
                raise ValueError(f"{msg} (got {_short(v)})")
            return v
        if not isinstance(v, (list, tuple)) or len(v) != 2 or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            raise ValueError(f"{msg} (got {_short(v)})")
        az, th = float(v[0]), float(v[1])
        if not math.isfinite(az):
            raise _Problems([((0,), f"azimuth must be a finite number (got {v[0]!r})")])
        if not (math.isfinite(th) and 0.0 <= th <= 180.0):
            raise _Problems([((1,), f"polar angle must lie in [0, 180] deg (got {v[1]!r})")])
        return [az, th]

    @property
    def facing_vector(self) -> np.ndarray | None:
        """Unit vector of ``facing`` in the room frame; None for ``"head"``."""
        if self.facing == "head":
            return None
        return Directions.from_degrees(*self.facing).vectors[0]


class SourceConfig(_Section):
    """One sound source: head-relative (azimuth/theta/distance) or absolute position."""

    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", max_length=64)
    role: Literal["target", "interferer"]
    azimuth_deg: float | None = None
    theta_deg: float | None = None
    distance_m: float | None = Field(None, gt=0)
    position_m: list[float] | None = None
    speech: str | None = None
    level_db: float = 0.0
    directivity: DirectivityConfig | None = None

    @field_validator("azimuth_deg", "distance_m", "level_db")
    @classmethod
    def _fin(cls, v):
        return None if v is None else _finite(v)

    @field_validator("theta_deg")
    @classmethod
    def _theta(cls, v):
        if v is None:
            return v
        if not (math.isfinite(v) and 0.0 <= v <= 180.0):
            raise ValueError(f"polar angle must lie in [0, 180] deg (got {v!r})")
        return v

    @field_validator("position_m")
    @classmethod
    def _pos(cls, v):
        return None if v is None else _point(v)

    @field_validator("speech")
    @classmethod
    def _speech(cls, v, info: ValidationInfo):
        return None if v is None else _resolve_speech(v, info)

    @model_validator(mode="after")
    def _cross(self):
        relative = [k for k in ("azimuth_deg", "theta_deg", "distance_m")
                    if getattr(self, k) is not None]
        if self.position_m is not None and relative:
            raise _Problems([((), "give either position_m (room coordinates) or "
                              "azimuth_deg/theta_deg/distance_m (head frame), not both")])
        if self.position_m is None:
            missing = [k for k in ("azimuth_deg", "distance_m") if getattr(self, k) is None]
            if missing:
                raise _Problems([((), "needs position_m, or azimuth_deg and distance_m "
                                  f"(theta_deg defaults to 90); missing {', '.join(missing)}")])
        return self


class SpeechConfig(_Section):
    """Default speech material per role, and signal durations."""

    target: str = "builtin:slt"
    interferer: str = "builtin:rms"
    duration_s: float = Field(366.0, gt=0)
    quick_duration_s: float = Field(15.0, gt=0)

    @field_validator("target", "interferer")
    @classmethod
    def _spec(cls, v, info: ValidationInfo):
        return _resolve_speech(v, info)

    @field_validator("duration_s", "quick_duration_s")
    @classmethod
    def _fin(cls, v):
        return _finite(v)


def _angles(v, lo, hi, what="azimuth"):
    if not v:
        raise ValueError("must list at least one angle")
    problems = [((i,), f"{what} must lie in [{lo:g}, {hi:g}] deg (got {x!r})")
                for i, x in enumerate(v) if not (math.isfinite(x) and lo <= x <= hi)]
    if problems:
        raise _Problems(problems)
    if len(set(v)) != len(v):
        raise ValueError(f"angles must be distinct (got {_short(v)})")
    return [float(x) for x in v]


class StudyConfig(_Section):
    """The reference two-speaker grid: one target and one interferer per scene."""

    target_azimuths_deg: list[float] = Field(default_factory=lambda: [0.0, 30.0, 60.0, 90.0,
                                                                      120.0, 150.0, 180.0])
    target_theta_deg: float = 90.0
    target_distance_m: float = Field(1.0, gt=0)
    interferer_azimuths_deg: list[float] = Field(default_factory=lambda: [15.0, 45.0, 75.0,
                                                                          105.0, 135.0, 165.0])
    interferer_theta_deg: list[float] = Field(default_factory=lambda: [90.0, 73.3])
    interferer_horizontal_distance_m: float = Field(1.0, gt=0)
    target_level_db: float = 0.0
    interferer_level_db: float = 0.0
    source_directivity: _Pattern = "omni"

    @field_validator("target_azimuths_deg", "interferer_azimuths_deg")
    @classmethod
    def _az(cls, v):
        return _angles(v, -360.0, 360.0)

    @field_validator("interferer_theta_deg")
    @classmethod
    def _th(cls, v):
        # theta = 0 or 180 would put the interferer infinitely high at a finite
        # horizontal distance.
        v = _angles(v, 0.0, 180.0, "polar angle")
        bad = [((i,), f"polar angle must lie strictly between 0 and 180 deg (got {x!r})")
               for i, x in enumerate(v) if x <= 0.0 or x >= 180.0]
        if bad:
            raise _Problems(bad)
        return v

    @field_validator("target_theta_deg")
    @classmethod
    def _tth(cls, v):
        if not (math.isfinite(v) and 0.0 <= v <= 180.0):
            raise ValueError(f"polar angle must lie in [0, 180] deg (got {v!r})")
        return v

    @field_validator("target_distance_m", "interferer_horizontal_distance_m",
                     "target_level_db", "interferer_level_db")
    @classmethod
    def _fin(cls, v):
        return _finite(v)

    @property
    def n_scenes(self) -> int:
        return (len(self.target_azimuths_deg) * len(self.interferer_theta_deg)
                * len(self.interferer_azimuths_deg))


class BeamformerConfig(_Section):
    """Settings of the RLSFI designs (consumed by ``sim.experiment``)."""

    designs: list[Literal["1d", "2d"]] = Field(default_factory=lambda: ["1d", "2d"])
    wng_db: float = -20.0
    fir_length: int = Field(1024, ge=16)
    beamwidth_deg: float = Field(20.0, gt=0, le=180)
    grid_step_deg: float = Field(5.0, gt=0, le=90)

    @field_validator("designs")
    @classmethod
    def _designs(cls, v):
        if not v:
            raise ValueError("must list at least one of '1d', '2d'")
        if len(set(v)) != len(v):
            raise ValueError(f"designs must be distinct (got {v})")
        return v

    @field_validator("wng_db")
    @classmethod
    def _wng(cls, v):
        return _finite(v)

    @field_validator("grid_step_deg")
    @classmethod
    def _step(cls, v):
        n = 180.0 / v
        if abs(n - round(n)) > 1e-9:
            raise ValueError(f"must divide 180 deg into whole steps (got {v!r})")
        return v


# --------------------------------------------------------------------------- Monte-Carlo
class Distribution(_Section):
    """A random parameter of the ``montecarlo`` section: exactly one of

    * ``uniform: [low, high]`` -- continuous uniform on [low, high) (low <= high);
    * ``choice: [v1, v2, ...]`` -- one of the values, equally likely;
    * ``integers: [low, high]`` -- a uniform integer in low..high, both included.

    A plain number instead of a mapping is a fixed value.
    """

    uniform: list[float] | None = None
    choice: list[float] | None = None
    integers: list[int] | None = None

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in ("uniform", "choice", "integers") if getattr(self, k) is not None]
        if len(given) != 1:
            raise _Problems([((), "give exactly one of 'uniform: [low, high]', 'choice: "
                              f"[values]' or 'integers: [low, high]' (got {given or 'none'})")])
        k = given[0]
        v = getattr(self, k)
        if any(not math.isfinite(x) for x in v):
            raise _Problems([((k,), f"values must be finite numbers (got {_short(v)})")])
        if k in ("uniform", "integers"):
            if len(v) != 2:
                raise _Problems([((k,), f"must be [low, high] (2 values), got {len(v)} values")])
            if v[0] > v[1]:
                raise _Problems([((k,), f"low must be <= high (got {_short(v)})")])
        elif not v:
            raise _Problems([((k,), "must list at least one value")])
        return self

    @property
    def kind(self) -> str:
        return next(k for k in ("uniform", "choice", "integers") if getattr(self, k) is not None)

    @property
    def support(self) -> tuple[float, float]:
        """(smallest, largest) value the distribution can produce."""
        v = getattr(self, self.kind)
        return float(min(v)), float(max(v))

    @property
    def is_integer(self) -> bool:
        return self.kind == "integers" or (self.kind == "choice" and all(
            float(x).is_integer() for x in self.choice))

    def sample(self, rng: np.random.Generator) -> float:
        if self.kind == "uniform":
            lo, hi = self.uniform
            return float(rng.uniform(lo, hi)) if hi > lo else float(lo)
        if self.kind == "choice":
            return float(self.choice[int(rng.integers(len(self.choice)))])
        lo, hi = self.integers
        return float(rng.integers(lo, hi + 1))


def _to_param(v):
    """A fixed number or a :class:`Distribution` mapping (one clear error either way)."""
    if isinstance(v, Distribution):
        return v
    if isinstance(v, dict):
        try:
            return Distribution.model_validate(v)
        except ValidationError as exc:
            problems = []
            for e in exc.errors():
                loc = tuple(e.get("loc", ()))
                if e.get("type") == "extra_forbidden":
                    problems.append((loc, "unknown key (allowed: uniform, choice, integers)"))
                    continue
                for path, msg in _translate(e):
                    sub = tuple(loc) if e.get("type") != "value_error" else ()
                    if e.get("type") == "value_error" and isinstance(
                            (e.get("ctx") or {}).get("error"), _Problems):
                        problems += [(loc + l2, m2) for l2, m2 in e["ctx"]["error"].items]
                        break
                    problems.append((sub, msg))
            raise _Problems(problems) from None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError("must be a number or a distribution ({uniform: [low, high]}, "
                         f"{{choice: [...]}} or {{integers: [low, high]}}); got "
                         f"{type(v).__name__} {_short(v)}")
    return _finite(float(v))


#: A Monte-Carlo parameter: a fixed number or a :class:`Distribution`.
Param = Annotated[Any, BeforeValidator(_to_param)]


def param_support(v) -> tuple[float, float]:
    """(low, high) of a fixed value or a :class:`Distribution`."""
    return (float(v), float(v)) if not isinstance(v, Distribution) else v.support


def sample_param(v, rng: np.random.Generator) -> float:
    """One draw of a fixed value (returned as is, the generator is untouched) or a
    :class:`Distribution`."""
    return float(v) if not isinstance(v, Distribution) else v.sample(rng)


def _check_range(v, lo: float | None, hi: float | None, what: str, *, lo_open=False,
                 hi_open=False, integer=False, where=()) -> list:
    """Problems of a parameter whose every possible value must lie in [lo, hi]."""
    a, b = param_support(v)
    loc = where + ((v.kind,) if isinstance(v, Distribution) else ())
    bad_lo = lo is not None and (a <= lo if lo_open else a < lo)
    bad_hi = hi is not None and (b >= hi if hi_open else b > hi)
    out = []
    if bad_lo or bad_hi:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        rng = f"{lb}{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}{rb}"
        out.append((loc, f"{what} must lie in {rng} (values range over {a:g}..{b:g})"))
    if integer:
        whole = (isinstance(v, Distribution) and v.is_integer) or (
            not isinstance(v, Distribution) and float(v).is_integer())
        if not whole:
            out.append((loc, f"{what} must be a whole number (a fixed integer, 'integers: "
                        "[low, high]' or a 'choice' of integers)"))
    return out


class MCTargetConfig(_Section):
    """The target of every trial (head frame)."""

    azimuth_deg: Param = 90.0
    theta_deg: Param = 90.0
    distance_m: Param = 1.0
    level_db: Param = 0.0

    @model_validator(mode="after")
    def _ranges(self):
        p = (_check_range(self.azimuth_deg, -360.0, 360.0, "azimuth", where=("azimuth_deg",))
             + _check_range(self.theta_deg, 0.0, 180.0, "polar angle", where=("theta_deg",))
             + _check_range(self.distance_m, 0.0, None, "distance", lo_open=True,
                            where=("distance_m",)))
        if p:
            raise _Problems(p)
        return self


class MCInterferersConfig(_Section):
    """The interferers of every trial: how many, and where (each drawn independently)."""

    count: Param = 1.0
    azimuth_deg: Param = Field(default_factory=lambda: Distribution(uniform=[0.0, 360.0]))
    theta_deg: Param = 90.0
    distance_m: Param = 1.0
    level_db: Param = 0.0

    @model_validator(mode="after")
    def _ranges(self):
        p = (_check_range(self.count, 0.0, 16.0, "number of interferers", integer=True,
                          where=("count",))
             + _check_range(self.azimuth_deg, -360.0, 360.0, "azimuth", where=("azimuth_deg",))
             + _check_range(self.theta_deg, 0.0, 180.0, "polar angle", where=("theta_deg",))
             + _check_range(self.distance_m, 0.0, None, "distance", lo_open=True,
                            where=("distance_m",)))
        if p:
            raise _Problems(p)
        return self

    @property
    def max_count(self) -> int:
        return int(param_support(self.count)[1])


class MCRoomConfig(_Section):
    """Random shoebox rooms; unset fields keep the ``room`` / ``head`` section's value."""

    dimensions_m: list[Param] | None = None
    t60_s: Param | None = None
    head_position_frac: list[Param] | None = None

    @model_validator(mode="after")
    def _ranges(self):
        p = []
        for name, lo, hi, lo_open, hi_open, what in (
                ("dimensions_m", 0.0, None, True, False, "room dimension"),
                ("head_position_frac", 0.0, 1.0, True, True, "head position fraction")):
            v = getattr(self, name)
            if v is None:
                continue
            if len(v) != 3:
                p.append(((name,), f"must list 3 values [x, y, z] (got {len(v)})"))
                continue
            for i, x in enumerate(v):
                p += _check_range(x, lo, hi, what, lo_open=lo_open, hi_open=hi_open,
                                  where=(name, i))
        if self.t60_s is not None:
            p += _check_range(self.t60_s, 0.0, None, "T60", lo_open=True, where=("t60_s",))
        if p:
            raise _Problems(p)
        return self


class MonteCarloConfig(_Section):
    """Random scenes for ``python -m sim.batch`` (see ``scenarios/README.md``)."""

    trials: int = Field(100, ge=1)
    seed: int | None = Field(None, ge=0)
    duration_s: float = Field(6.0, gt=0)
    target: MCTargetConfig = Field(default_factory=MCTargetConfig)
    interferers: MCInterferersConfig = Field(default_factory=MCInterferersConfig)
    room: MCRoomConfig = Field(default_factory=MCRoomConfig)
    look_step_deg: float | None = Field(5.0, gt=0, le=90)
    elevated_threshold_deg: float = Field(5.0, ge=0, le=90)

    @field_validator("duration_s")
    @classmethod
    def _fin(cls, v):
        return _finite(v)

    @field_validator("look_step_deg")
    @classmethod
    def _step(cls, v):
        if v is None:
            return v
        n = 180.0 / v
        if abs(n - round(n)) > 1e-9:
            raise ValueError(f"must divide 180 deg into whole steps (got {v!r})")
        return v


def _montecarlo_problems(sc) -> list:
    """Worst-case geometry / T60 checks of the montecarlo section against the room.

    Conservative: every source may point along any room axis at its largest distance
    (only the vertical reach uses the polar-angle range, when the head is upright), so
    every trial the section can draw is valid.
    """
    mc = sc.montecarlo
    base = ("montecarlo",)
    problems = []
    if sc.study is not None:
        problems.append((base, "cannot be combined with a 'study' grid"))
    if sc.sources:
        problems.append((("sources",), "must be empty with a 'montecarlo' section (the "
                         "trials draw their own target and interferers)"))
    if sc.room.dimensions_m is None:
        problems.append((("room", "dimensions_m"), "the montecarlo section needs a shoebox "
                         "room (dimensions_m), not a mesh"))
    if problems:
        return problems
    dims = mc.room.dimensions_m or sc.room.dimensions_m
    d_lo = [param_support(x)[0] for x in dims]
    d_hi = [param_support(x)[1] for x in dims]
    if mc.room.head_position_frac is not None:
        fr = [param_support(x) for x in mc.room.head_position_frac]
    else:
        fr = [(p / L, p / L) for p, L in zip(sc.head.position_m, sc.room.dimensions_m)]
    r = sc.head.radius_m
    # largest source distance and vertical reach
    srcs = [mc.target] + ([mc.interferers] if mc.interferers.max_count > 0 else [])
    d_max = max(param_support(s.distance_m)[1] for s in srcs)
    for s, name in ((mc.target, "target"), (mc.interferers, "interferers")):
        lo = param_support(s.distance_m)[0]
        if lo <= r + CLEARANCE_M:
            problems.append((base + (name, "distance_m"), (
                f"a {name} distance of {lo:g} m would be inside the head (must be > head "
                f"radius {r:g} m + {CLEARANCE_M:g} m)")))
    upright = np.allclose(sc.head.rotation, np.eye(3))
    if upright:
        up = max(d * max(math.cos(math.radians(param_support(s.theta_deg)[0])), 0.0)
                 for s in srcs for d in [param_support(s.distance_m)[1]])
        down = max(d * max(-math.cos(math.radians(param_support(s.theta_deg)[1])), 0.0)
                   for s in srcs for d in [param_support(s.distance_m)[1]])
        reach = [(d_max, d_max), (d_max, d_max), (down, up)]
    else:
        reach = [(d_max, d_max)] * 3
    where = (base + ("room", "dimensions_m") if mc.room.dimensions_m is not None
             else ("room", "dimensions_m"))
    m = SOURCE_WALL_MARGIN_M
    for i, axis in enumerate("xyz"):
        low_gap = fr[i][0] * d_lo[i]              # head coordinate, smallest
        high_gap = (1.0 - fr[i][1]) * d_lo[i]     # distance to the far wall, smallest
        need_lo = max(reach[i][0] + m, r + CLEARANCE_M)
        need_hi = max(reach[i][1] + m, r + CLEARANCE_M)
        if low_gap < need_lo or high_gap < need_hi:
            problems.append((where + (i,), (
                f"room {axis} extent {d_lo[i]:g} m (smallest) is too small: the head sits "
                f"{low_gap:.3g} m / {high_gap:.3g} m from the walls (worst case) but sources "
                f"reach up to {max(reach[i]):.3g} m from it along {axis} (+ {m:g} m wall "
                "margin)")))
    if sc.room.mode != "anechoic":
        t60 = mc.room.t60_s if mc.room.t60_s is not None else sc.room.t60_s
        if t60 is None:
            problems.append((base + ("room", "t60_s"), "random rooms need a T60 (here or in "
                             "room.t60_s); per-wall absorption is not drawn"))
        else:
            t_lo, t_hi = param_support(t60)
            v_lo, s_lo, _ = _shoebox_volume_area(d_lo)
            v_hi, s_hi, _ = _shoebox_volume_area(d_hi)
            a_min = _SABINE * v_lo / (s_lo * t_hi)
            a_max = _SABINE * v_hi / (s_hi * t_lo)
            if a_min < MIN_ABSORPTION or a_max > 1.0:
                tw = (base + ("room", "t60_s")) if mc.room.t60_s is not None else ("room", "t60_s")
                problems.append((tw, (
                    f"T60 {t_lo:g}..{t_hi:g} s is not reachable in every drawn room: Sabine "
                    f"needs mean absorption {a_min:.3g}..{a_max:.3g} (must lie in "
                    f"[{MIN_ABSORPTION:g}, 1])")))
    return problems


class Scenario(_Section):
    """A complete scenario; see ``scenarios/README.md`` for every field."""

    name: str = Field(min_length=1)
    fs: int = Field(16000, gt=0)
    seed: int = Field(0, ge=0)
    room: RoomConfig
    head: HeadConfig
    sources: list[SourceConfig] = Field(default_factory=list)
    speech: SpeechConfig = Field(default_factory=SpeechConfig)
    study: StudyConfig | None = None
    montecarlo: MonteCarloConfig | None = None
    beamformer: BeamformerConfig = Field(default_factory=BeamformerConfig)
    metrics: list[Literal["fwsegsnr", "si_sdr", "pesq", "stoi"]] = Field(
        default_factory=lambda: ["fwsegsnr", "si_sdr"])

    _path: str | None = PrivateAttr(None)

    @field_validator("metrics")
    @classmethod
    def _metrics(cls, v):
        if not v:
            raise ValueError(f"must list at least one of {', '.join(_METRICS)}")
        if len(set(v)) != len(v):
            raise ValueError(f"metrics must be distinct (got {v})")
        return v

    @model_validator(mode="after")
    def _cross(self):
        problems = []
        # --- sources -------------------------------------------------------
        if self.study is not None and self.sources:
            problems.append((("sources",), "must be empty when a 'study' grid is given "
                             "(the study places one target and one interferer per scene)"))
        if self.montecarlo is not None:
            problems += _montecarlo_problems(self)
        elif self.study is None:
            if not self.sources:
                problems.append((("sources",), "list at least one source (or give a 'study')"))
            elif not any(s.role == "target" for s in self.sources):
                problems.append((("sources",), "needs at least one source with role 'target'"))
            seen = {}
            for i, s in enumerate(self.sources):
                if s.name in seen:
                    problems.append((("sources", i, "name"), f"duplicate source name {s.name!r}"
                                     f" (also sources[{seen[s.name]}])"))
                seen.setdefault(s.name, i)
        if self.room.mesh is not None:
            mesh_msg = ("directional sources need a shoebox room (dimensions_m); a mesh "
                        "room supports only 'omni'")
            for i, s in enumerate(self.sources):
                if s.directivity is not None and s.directivity.pattern != "omni":
                    problems.append((("sources", i, "directivity", "pattern"), mesh_msg))
            if self.study is not None and self.study.source_directivity != "omni":
                problems.append((("study", "source_directivity"), mesh_msg))
        if problems:
            raise _Problems(problems)
        # --- fs --------------------------------------------------------------
        # (fs > 0 is a field constraint.) A SOFA head's own fs is checked by SofaHead.
        # --- geometry ----------------------------------------------------------
        head = np.asarray(self.head.position_m)
        r = self.head.radius_m
        dims = self.room.dimensions_m
        if dims is not None:
            for i, (axis, p, length) in enumerate(zip("xyz", head, dims)):
                if p - r - CLEARANCE_M < 0.0 or p + r + CLEARANCE_M > length:
                    problems.append((("head", "position_m", i), (
                        f"head centre {axis} = {p:g} m must be at least the head radius "
                        f"{r:g} m + {CLEARANCE_M:g} m from the walls (room {axis} range "
                        f"0..{length:g} m)")))
        elif self.room.mesh is not None:
            problems += _mesh_inside(self.room.mesh, head[None], [("head", "position_m")])
        seen_msgs = set()
        for scene in self._expand():
            for src, loc in zip(scene.sources, scene._locs):
                msgs = []
                if src.distance_m <= r + CLEARANCE_M:
                    msgs.append((loc, f"source {src.name!r} is inside the head: "
                                 f"{src.distance_m:.3g} m from the head centre <= head radius "
                                 f"{r:g} m + {CLEARANCE_M:g} m"))
                if dims is not None:
                    for i, (axis, p, length) in enumerate(zip("xyz", src.position_m, dims)):
                        m = SOURCE_WALL_MARGIN_M
                        if p < m or p > length - m:
                            msgs.append((loc, (
                                f"source {src.name!r} at {axis} = {p:.3g} m is outside the "
                                f"room (must lie in [{m:g}, {length - m:g}] m, "
                                f"{m:g} m from the walls)")))
                for item in msgs:
                    if item not in seen_msgs:
                        seen_msgs.add(item)
                        problems.append(item)
            if self.room.mesh is not None and dims is None:
                for item in _mesh_inside(self.room.mesh,
                                         np.array([s.position_m for s in scene.sources]),
                                         scene._locs):
                    if item not in seen_msgs:
                        seen_msgs.add(item)
                        problems.append(item)
        # --- speech ----------------------------------------------------------
        specs: dict[str, list[tuple]] = {}
        drawn = self.study is not None or self.montecarlo is not None
        if drawn or any(s.speech is None and s.role == "target" for s in self.sources):
            specs.setdefault(self.speech.target, []).append(("speech", "target"))
        if drawn or any(s.speech is None and s.role == "interferer" for s in self.sources):
            specs.setdefault(self.speech.interferer, []).append(("speech", "interferer"))
        for i, s in enumerate(self.sources):
            if s.speech is not None:
                specs.setdefault(s.speech, []).append(("sources", i, "speech"))
        for spec, locs in specs.items():
            msg = _speech_check(spec)
            if msg:
                problems += [(loc, msg) for loc in locs]
        if problems:
            raise _Problems(problems)
        return self

    # -- scenes ------------------------------------------------------------------
    @property
    def path(self) -> str | None:
        """The file this scenario was loaded from (None if built from a dict)."""
        return self._path

    @property
    def n_scenes(self) -> int:
        if self.montecarlo is not None:
            return 0                        # see montecarlo.trials / sim.batch
        return self.study.n_scenes if self.study is not None else 1

    def scenes(self) -> list["SceneSpec"]:
        """Every scene: the study grid (target az x interferer theta x interferer az,
        in that nesting order), or one scene made of ``sources``."""
        return self._expand()

    def scene(self, index: int) -> "SceneSpec":
        scenes = self._expand()
        if not -len(scenes) <= index < len(scenes):
            raise IndexError(f"scene index {index} out of range (scenario has "
                             f"{len(scenes)} scenes, 0..{len(scenes) - 1})")
        return scenes[index]

    def _expand(self) -> list["SceneSpec"]:
        if self.montecarlo is not None:     # trials are drawn by sim.batch, not expanded
            return []
        head = np.asarray(self.head.position_m, dtype=float)
        rot = self.head.rotation
        if self.study is None:
            srcs, locs = [], []
            for i, s in enumerate(self.sources):
                speech = s.speech or getattr(self.speech, s.role)
                d = s.directivity
                dkw = {} if d is None else dict(
                    directivity=d.pattern,
                    facing=None if d.facing_vector is None else tuple(d.facing_vector))
                if s.position_m is not None:
                    src = _source_abs(s.name, s.role, s.position_m, head, rot, speech,
                                      s.level_db)
                    locs.append(("sources", i, "position_m"))
                else:
                    theta = 90.0 if s.theta_deg is None else s.theta_deg
                    src = _source_rel(s.name, s.role, s.azimuth_deg, theta,
                                      s.distance_m, head, rot, speech, s.level_db)
                    locs.append(("sources", i))
                srcs.append(dataclasses.replace(src, **dkw) if dkw else src)
            label = "_".join(f"{s.name}" for s in srcs)
            return [SceneSpec(0, label, tuple(srcs), _locs=tuple(locs))]
        st = self.study
        out = []
        k = 0
        for ti, taz in enumerate(st.target_azimuths_deg):
            for hi, ith in enumerate(st.interferer_theta_deg):
                for ii, iaz in enumerate(st.interferer_azimuths_deg):
                    t_dist = st.target_distance_m
                    i_dist = st.interferer_horizontal_distance_m / math.sin(math.radians(ith))
                    target = _source_rel("target", "target", taz, st.target_theta_deg, t_dist,
                                         head, rot, self.speech.target, st.target_level_db)
                    interf = _source_rel("interferer", "interferer", iaz, ith, i_dist, head,
                                         rot, self.speech.interferer, st.interferer_level_db)
                    if st.source_directivity != "omni":     # both face the head
                        target = dataclasses.replace(target,
                                                     directivity=st.source_directivity)
                        interf = dataclasses.replace(interf,
                                                     directivity=st.source_directivity)
                    label = f"t{taz:03g}_i{iaz:03g}_th{ith:g}"
                    out.append(SceneSpec(
                        k, label, (target, interf), target_azimuth_deg=taz,
                        interferer_azimuth_deg=iaz, interferer_theta_deg=ith,
                        _locs=(("study", "target_azimuths_deg", ti),
                               ("study", "interferer_azimuths_deg", ii))))
                    k += 1
        return out


def _mesh_inside(mesh_path, points, locs) -> list:
    try:
        m = _load_mesh(mesh_path)
        lo, hi = m.bounds
    except Exception as exc:  # noqa: BLE001
        return [(("room", "mesh"), str(exc))]
    out = []
    try:
        inside = m.contains(points) if m.is_watertight else None
    except Exception:  # noqa: BLE001 -- ray backend missing: bounding box only
        inside = None
    for p, loc, k in zip(points, locs, range(len(points))):
        ok = bool(np.all(p >= lo) and np.all(p <= hi)) and (inside is None or bool(inside[k]))
        if not ok:
            out.append((loc, f"position {np.round(p, 3).tolist()} m lies outside the room mesh"))
    return out


# --------------------------------------------------------------------------- scenes
@dataclass(frozen=True)
class SceneSource:
    """A source placed in a scene.

    ``position_m`` is in room coordinates; ``azimuth_deg``, ``theta_deg`` and
    ``distance_m`` give its direction (from the head towards the source) and distance
    in the head frame. ``directivity`` is the source's pattern and ``facing`` its
    on-axis direction in the room frame (None: pointing at the head centre).
    """

    name: str
    role: str
    position_m: np.ndarray
    azimuth_deg: float
    theta_deg: float
    distance_m: float
    speech: str
    level_db: float = 0.0
    directivity: str = "omni"               # pattern (sim.room.DIRECTIVITY_PATTERNS)
    facing: tuple | None = None             # room-frame unit vector; None: the head centre

    @property
    def direction(self) -> Directions:
        return Directions.from_degrees(self.azimuth_deg, self.theta_deg)


def _source_rel(name, role, az_deg, theta_deg, dist, head, rot, speech, level) -> SceneSource:
    v = Directions.from_degrees(az_deg, theta_deg).vectors[0] * dist
    pos = head + rot @ v
    return SceneSource(name, role, pos, float(np.mod(az_deg, 360.0)), float(theta_deg),
                       float(dist), speech, float(level))


def _source_abs(name, role, position, head, rot, speech, level) -> SceneSource:
    pos = np.asarray(position, dtype=float)
    v = rot.T @ (pos - head)
    dist = float(np.linalg.norm(v))
    if dist == 0.0:
        az, th = 90.0, 90.0
    else:
        d = Directions.from_vectors(v)
        az, th = float(d.azimuth_deg[0]), float(d.theta_deg[0])
    return SceneSource(name, role, pos, az, th, dist, speech, float(level))


@dataclass(frozen=True)
class SceneSpec:
    """One scene to simulate: the sources with positions and head-frame directions.

    ``target_azimuth_deg``, ``interferer_azimuth_deg`` and ``interferer_theta_deg``
    are the study coordinates (None for a scene built from ``sources``).
    """

    index: int
    label: str
    sources: tuple[SceneSource, ...]
    target_azimuth_deg: float | None = None
    interferer_azimuth_deg: float | None = None
    interferer_theta_deg: float | None = None
    _locs: tuple = field(default=(), repr=False, compare=False)

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.sources]

    @property
    def roles(self) -> dict[str, str]:
        return {s.name: s.role for s in self.sources}

    @property
    def positions(self) -> dict[str, np.ndarray]:
        return {s.name: s.position_m for s in self.sources}

    @property
    def speech(self) -> dict[str, str]:
        return {s.name: s.speech for s in self.sources}

    @property
    def levels_db(self) -> dict[str, float]:
        return {s.name: s.level_db for s in self.sources}

    @property
    def targets(self) -> list[SceneSource]:
        return [s for s in self.sources if s.role == "target"]

    @property
    def interferers(self) -> list[SceneSource]:
        return [s for s in self.sources if s.role == "interferer"]

    def source(self, name: str) -> SceneSource:
        for s in self.sources:
            if s.name == name:
                return s
        raise KeyError(f"scene {self.label!r} has no source {name!r} (has {self.names})")


# --------------------------------------------------------------------------- loading
def parse_scenario(data, *, base_dir=None, source: str = "<dict>") -> Scenario:
    """Validate a scenario mapping. Relative paths resolve against ``base_dir``
    (default: the working directory). Raises :class:`ScenarioError`."""
    if not isinstance(data, dict):
        raise ScenarioError([("", "a scenario must be a mapping of sections (name, room, "
                              f"head, ...), got {type(data).__name__}")], source)
    bad = [k for k in data if not isinstance(k, str)]
    if bad:
        raise ScenarioError([(str(k), "keys must be strings") for k in bad], source)
    try:
        sc = Scenario.model_validate(data, context={"base_dir": str(base_dir or os.getcwd())})
    except ValidationError as exc:
        raise _wrap(exc, source) from None
    except ScenarioError:
        raise
    except (ValueError, TypeError, OSError) as exc:  # defensive: validators' own bugs
        raise ScenarioError([("", f"{type(exc).__name__}: {exc}")], source) from None
    return sc


def load_scenario(path) -> Scenario:
    """Read and validate a YAML scenario file.

    Raises
    ------
    ScenarioError
        One line per problem: ``<file>: <field path>: <message>``.
    """
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError([("", f"cannot read scenario file: {exc.strerror or exc}")],
                            source) from None
    except UnicodeDecodeError:
        raise ScenarioError([("", "scenario file is not UTF-8 text")], source) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ScenarioError([("", f"invalid YAML: {where}{problem}")], source) from None
    if data is None:
        raise ScenarioError([("", "scenario file is empty")], source)
    sc = parse_scenario(data, base_dir=path.resolve().parent, source=source)
    sc._path = str(path.resolve())
    return sc
