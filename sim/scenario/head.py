"""The head section of a scenario and its microphone mismatch: every registered head model
(:data:`sim.head.registry.HEAD_MODELS`: sphere, free field, SOFA, mesh, a plugin's) from
one set of keys, checked at load against what the model reads.

Units: degrees in ``*_deg`` names, metres in ``*_m``; fs in Hz. The section forbids
unknown keys (see ``scenarios/README.md``).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import Field, PrivateAttr, ValidationInfo, field_validator, model_validator

from sim.geometry import Directions, rotation_matrix
from sim.head.factory import HEAD_LAYOUTS, SHIPPED_MESHES
from sim.head.measured import PLACEMENTS
from sim.head.registry import HEAD_MODELS, HeadFacts, HeadOptionError
from sim.scenario.errors import Problems, short
from sim.scenario.fields import (
    DEFAULT_HEAD_RADIUS_M,
    DEFAULT_SOURCE_DISTANCE_M,
    Section,
    existing_file,
    finite,
    point,
)

__all__ = ["MismatchConfig", "HeadConfig"]

#: The section's keys that only some head models read (the rest every model may use).
_MODEL_KEYS = ("layout", "positions_file", "mic_directions_deg", "placement", "sofa_path",
               "sofa_interpolation", "mesh_path")
#: Of those, the keys with a default: refused for a model only when not the default.
_DEFAULTED = ("placement", "sofa_interpolation")
#: The keys that name the microphones, the first given wins (its messages).
_MICROPHONE_KEYS = ("positions_file", "layout", "mic_directions_deg")
#: Section key -> builder option (:data:`sim.head.registry.OPTION_KEYS`), where they differ.
_OPTION = {"mic_directions_deg": "mic_directions"}
_KEY = {v: k for k, v in _OPTION.items()}


class MismatchConfig(Section):
    """Random per-microphone gain and phase errors (seeded by the scenario seed)."""

    gain_db_std: float = Field(0.0, ge=0, le=20)
    phase_deg_std: float = Field(0.0, ge=0, le=180)


class HeadConfig(Section):
    """The head (or free-field array) carrying the microphones.

    The microphones of ``sphere`` and ``freefield``: a named ``layout``
    (:data:`sim.head.factory.HEAD_LAYOUTS`), a ``positions_file`` (CSV of x_m, y_m, z_m: a
    fitted sphere, :mod:`sim.head.measured`), ``mic_directions_deg`` on ``radius_m``, or
    by default the invented ``nao_like`` layout on ``radius_m``."""

    #: A head model of :data:`sim.head.registry.HEAD_MODELS` (the package's ``sphere``,
    #: ``sofa``, ``freefield``, ``mesh``, or a plugin's).
    model: str = "sphere"
    #: The model's own parameters (a plugin model's; the package's take none).
    params: dict[str, Any] | None = None
    layout: str | None = None
    positions_file: str | None = None
    placement: Literal[PLACEMENTS] = "project"
    sofa_path: str | None = None
    # model mesh: a mesh file, or a shipped mesh's name (sim.head.factory.SHIPPED_MESHES)
    mesh_path: str | None = None
    # model mesh: the BEM head tabulated once on sphere_grid(step) and read back like a
    # measured head (sim.head.tabulated); null: the surface integral for every
    # direction and distance (hours for a study)
    mesh_table_step_deg: float | None = Field(5.0, gt=0, le=90)
    sofa_interpolation: Literal["nearest", "spherical_harmonics"] = "nearest"
    radius_m: float = Field(DEFAULT_HEAD_RADIUS_M, gt=0)
    # The study designed its beamformers from HRTFs measured at 1.1 m; the room
    # simulation always uses each arrival's own distance instead.
    design_distance_m: float | None = Field(DEFAULT_SOURCE_DISTANCE_M, gt=0)
    mic_directions_deg: list[list[float]] | None = None
    n_mics: int | None = Field(None, ge=1)
    position_m: list[float]
    yaw_deg: float = Field(0.0, ge=-360, le=360)
    pitch_deg: float = Field(0.0, ge=-360, le=360)
    roll_deg: float = Field(0.0, ge=-360, le=360)
    self_noise_snr_db: float | None = Field(None, ge=-60, le=200)
    mismatch: MismatchConfig | None = None
    _facts: HeadFacts | None = PrivateAttr(default=None)

    @field_validator("radius_m", "design_distance_m", "yaw_deg", "pitch_deg", "roll_deg",
                     "self_noise_snr_db")
    @classmethod
    def _fin(cls, v):
        return None if v is None else finite(v)

    @field_validator("position_m")
    @classmethod
    def _pos(cls, v):
        return point(v)

    @field_validator("sofa_path", "positions_file")
    @classmethod
    def _files(cls, v, info: ValidationInfo):
        what = {"sofa_path": "SOFA", "positions_file": "positions"}[info.field_name]
        return existing_file(v, info, what)

    @field_validator("mesh_path")
    @classmethod
    def _mesh(cls, v, info: ValidationInfo):
        if v is None or v in SHIPPED_MESHES:
            return v
        return existing_file(v, info, "mesh")

    @field_validator("layout")
    @classmethod
    def _layout(cls, v):
        if v is not None and v not in HEAD_LAYOUTS:
            raise ValueError(f"unknown layout {v!r} (known: {', '.join(HEAD_LAYOUTS)})")
        return v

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
                problems.append(((i,), f"must be [azimuth_deg, theta_deg] (got {short(pair)})"))
            elif not 0.0 <= pair[1] <= 180.0:
                problems.append(((i, 1), f"theta must lie in [0, 180] deg (got {pair[1]!r})"))
            elif not -360.0 <= pair[0] <= 360.0:
                problems.append(((i, 0), f"azimuth must lie in [-360, 360] deg (got "
                                 f"{pair[0]!r})"))
        if problems:
            raise Problems(problems)
        return [[float(a), float(t)] for a, t in v]

    @field_validator("model")
    @classmethod
    def _model(cls, v):
        if v not in HEAD_MODELS:
            raise ValueError(f"must be a head model, one of {', '.join(HEAD_MODELS)} (got "
                             f"{v!r}; a plugin's model needs its file under plugins:)")
        return v

    @model_validator(mode="after")
    def _cross(self):
        """The keys the model reads (:data:`sim.head.registry.HEAD_MODELS`), one source of
        microphones, then the head's facts: its microphone count against ``n_mics``, its
        radius (set here where ``radius_m`` is not given: the position checks then use
        the head's real size, and a dumped and re-read scenario (the batch's draws)
        names the same radius, so it builds the same head) against
        ``design_distance_m``."""
        entry = HEAD_MODELS[self.model]
        problems = []
        if self.model != "mesh" and "mesh_table_step_deg" in self.model_fields_set \
                and self.mesh_table_step_deg != type(self).model_fields[
                    "mesh_table_step_deg"].default:
            problems.append((("mesh_table_step_deg",), f"only used with model 'mesh' "
                             f"(model is {self.model!r}); remove it"))
        step = self.mesh_table_step_deg
        if step is not None and abs(180.0 / step - round(180.0 / step)) > 1e-9:
            problems.append((("mesh_table_step_deg",), f"must divide 180 into whole steps "
                             f"(e.g. 5, 10, 15; got {step:g})"))
        for key in _MODEL_KEYS:
            option = _OPTION.get(key, key)
            if option in entry.keys or getattr(self, key) is None:
                continue
            if key in _DEFAULTED and getattr(self, key) == type(self).model_fields[key].default:
                continue                      # (a dumped scenario writes every default)
            users = [n for n, e in HEAD_MODELS.items() if option in e.keys]
            problems.append(((key,), f"only used with model{'s' if len(users) > 1 else ''}"
                             f" {', '.join(map(repr, users))} (model is {self.model!r}); "
                             "remove it"))
        for option, hint in entry.required.items():
            key = _KEY.get(option, option)
            if getattr(self, key) is None:
                problems.append(((key,), f"required for model {self.model!r}"
                                 + (f" ({hint})" if hint else "")))
        given = [k for k in _MICROPHONE_KEYS if getattr(self, k) is not None
                 and _OPTION.get(k, k) in entry.keys]
        for key in given[1:]:
            source = (f"layout {self.layout!r}" if given[0] == "layout"
                      and HEAD_LAYOUTS[self.layout] is None else given[0])
            problems.append(((key,), f"remove it: the microphones come from {source}"))
        if problems:
            raise Problems(problems)
        try:
            facts = self._facts_of(entry)
        except HeadOptionError as exc:
            raise Problems([((_KEY.get(exc.key, exc.key),), str(exc).splitlines()[0])]) \
                from None
        except Exception as exc:  # noqa: BLE001 (a plugin's builder: any failure, one line)
            cause = str(exc).splitlines()[0] if str(exc) else ""
            what = cause if isinstance(exc, ValueError) else f"{type(exc).__name__}: {cause}"
            raise Problems([(("model",), f"the {self.model} head cannot be built: "
                             f"{what}")]) from None
        self._facts = facts                    # a private attribute: allowed when frozen
        if self.n_mics is not None and facts.n_mics is not None \
                and self.n_mics != facts.n_mics:
            source = given[0] if given else facts.source
            problems.append((("n_mics",), f"is {self.n_mics} but {source} has "
                             f"{facts.n_mics} microphones"))
        if facts.radius_m is not None and "radius_m" not in self.model_fields_set:
            object.__setattr__(self, "radius_m", facts.radius_m)   # frozen: set once, here
        if ("design_distance_m" in entry.keys and self.design_distance_m is not None
                and self.design_distance_m <= self.radius_m):
            problems.append((("design_distance_m",), f"must exceed radius_m = "
                             f"{self.radius_m:g} m (got {self.design_distance_m:g} m)"))
        if problems:
            raise Problems(problems)
        return self

    def _facts_of(self, entry) -> HeadFacts:
        """The model's probe, or the head built once (file read, sphere fitted, mesh
        checked and microphones projected; no transfer function computed)."""
        options = self.head_options()
        params = options.pop("params")
        options.pop("model")
        if entry.probe is not None:
            return entry.call(entry.probe, options, None, params)
        head = entry.call(entry.build, options, None, params)
        radius = getattr(head, "radius", None)
        if radius is None:
            radius = float(np.max(np.linalg.norm(head.mic_positions_m, axis=1)))
        return HeadFacts(int(head.n_mics), float(radius), f"the {self.model} head")

    @property
    def mic_count(self) -> int | None:
        """The head's microphone count as known at load (None: not known without
        building it)."""
        if self.n_mics is not None:
            return int(self.n_mics)
        return self._facts.n_mics if self._facts is not None else None

    @property
    def measured_layout(self) -> str | None:
        """The field that names measured positions (``positions_file``, or ``layout``
        when the named layout has a positions file), or None."""
        if self.positions_file is not None:
            return "positions_file"
        if self.layout is not None and HEAD_LAYOUTS[self.layout] is not None:
            return "layout"
        return None

    def head_options(self) -> dict:
        """The keyword arguments of :func:`sim.head.factory.make_head` (without ``fs``).

        ``radius_m`` only where the scenario gives it (a measured layout's then replaces
        the fitted radius; otherwise the model's own default)."""
        radius = self.radius_m if "radius_m" in self.model_fields_set else None
        return dict(model=self.model, layout=self.layout, positions_file=self.positions_file,
                    placement=self.placement, radius_m=radius,
                    mic_directions=self.mic_directions,
                    design_distance_m=self.design_distance_m, sofa_path=self.sofa_path,
                    sofa_interpolation=self.sofa_interpolation, mesh_path=self.mesh_path,
                    params=dict(self.params) if self.params else None)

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
