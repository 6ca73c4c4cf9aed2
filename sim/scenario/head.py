"""The head section of a scenario and its microphone mismatch: every head model (sphere,
free field, SOFA, mesh) from one set of keys, checked at load.

Units: degrees in ``*_deg`` names, metres in ``*_m``; fs in Hz. The section forbids
unknown keys (see ``scenarios/README.md``).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator

from sim.geometry import Directions, rotation_matrix
from sim.head.factory import HEAD_LAYOUTS, MODELS, SHIPPED_MESHES, make_head
from sim.head.measured import PLACEMENTS
from sim.scenario.errors import Problems, short
from sim.scenario.fields import (
    DEFAULT_HEAD_RADIUS_M,
    DEFAULT_SOURCE_DISTANCE_M,
    Section,
    existing_file,
    finite,
    point,
    sofa_receivers,
)

__all__ = ["MismatchConfig", "HeadConfig"]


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

    model: Literal[MODELS] = "sphere"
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

    @model_validator(mode="after")
    def _cross(self):
        problems = []
        if self.model != "mesh" and self.mesh_path is not None:
            problems.append((("mesh_path",), f"only used with model 'mesh' (model is "
                             f"{self.model!r})"))
        if self.model != "mesh" and "mesh_table_step_deg" in self.model_fields_set:
            problems.append((("mesh_table_step_deg",), f"only used with model 'mesh' "
                             f"(model is {self.model!r})"))
        step = self.mesh_table_step_deg
        if step is not None and abs(180.0 / step - round(180.0 / step)) > 1e-9:
            problems.append((("mesh_table_step_deg",), f"must divide 180 into whole steps "
                             f"(e.g. 5, 10, 15; got {step:g})"))
        if self.model == "mesh":
            problems += self._mesh_problems()
        elif self.model == "sofa":
            if self.sofa_path is None:
                problems.append((("sofa_path",), "required for model 'sofa'"))
            for key in ("mic_directions_deg", "layout", "positions_file"):
                if getattr(self, key) is not None:
                    problems.append(((key,), f"a SOFA head defines its own microphones; "
                                     f"remove {key}"))
            if self.sofa_path is not None and self.n_mics is not None:
                n = sofa_receivers(self.sofa_path)
                if isinstance(n, str):
                    problems.append((("sofa_path",), n))
                elif n != self.n_mics:
                    problems.append((("n_mics",), f"is {self.n_mics} but the SOFA file has "
                                     f"{n} receivers"))
        elif self.measured_layout is not None:
            problems += self._measured_problems()
        else:
            if self.sofa_path is not None:
                problems.append((("sofa_path",), f"only used with model 'sofa' (model is "
                                 f"{self.model!r})"))
            if self.layout is not None and self.mic_directions_deg is not None:
                problems.append((("mic_directions_deg",), f"remove it: the microphones "
                                 f"come from layout {self.layout!r}"))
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
            raise Problems(problems)
        return self

    def _mesh_problems(self) -> list:
        """Model ``mesh``: the mesh and its microphones, built once (the mesh checked, the
        microphones projected; no BEM solve). Without ``radius_m`` the field is set to
        the mesh's bounding radius (the position checks then use the head's size)."""
        if self.mesh_path is None:
            return [(("mesh_path",), "required for model 'mesh' (a mesh file or one of "
                     f"{', '.join(SHIPPED_MESHES)})")]
        for key in ("sofa_path",):
            if getattr(self, key) is not None:
                return [((key,), "only used with model 'sofa'; remove it")]
        given = [k for k in ("layout", "positions_file", "mic_directions_deg")
                 if getattr(self, k) is not None]
        if len(given) > 1:
            return [((given[1],), f"remove it: the microphones come from {given[0]}")]
        try:
            head = make_head(**self.head_options())
        except ValueError as exc:
            field = "mesh_path" if "mesh" in str(exc).split(":")[0] else (
                given[0] if given else "mesh_path")
            return [((field,), str(exc).splitlines()[0])]
        problems = []
        if self.n_mics is not None and self.n_mics != head.n_mics:
            problems.append((("n_mics",), f"is {self.n_mics} but the mesh head has "
                             f"{head.n_mics} microphones"))
        if "radius_m" not in self.model_fields_set:
            object.__setattr__(self, "radius_m", head.radius)   # frozen: set once, here
        return problems

    @property
    def measured_layout(self) -> str | None:
        """The field that names measured positions (``positions_file``, or ``layout``
        when the named layout has a positions file), or None."""
        if self.positions_file is not None:
            return "positions_file"
        if self.layout is not None and HEAD_LAYOUTS[self.layout] is not None:
            return "layout"
        return None

    def _measured_problems(self) -> list:
        """Conflicting keys, and the head built once (file read, sphere fitted).

        Without ``radius_m`` the field is set to the fitted sphere's radius: the
        position checks then use the head's real size, and a dumped and re-read scenario
        (the batch's draws) names the same radius explicitly, so it builds the same head.
        """
        problems = []
        for key in ("sofa_path", "mic_directions_deg", "layout"):
            if key != self.measured_layout and getattr(self, key) is not None:
                problems.append(((key,), f"remove it: the microphones come from "
                                 f"{self.measured_layout}"))
        if problems:
            return problems
        try:
            head = make_head(**dict(self.head_options(), model="sphere"))  # its radius
        except ValueError as exc:
            return [((self.measured_layout,), str(exc).splitlines()[0])]
        if self.n_mics is not None and self.n_mics != head.n_mics:
            problems.append((("n_mics",), f"is {self.n_mics} but {self.measured_layout} has "
                             f"{head.n_mics} microphones"))
        if "radius_m" not in self.model_fields_set:
            object.__setattr__(self, "radius_m", head.radius)   # frozen: set once, here
        return problems

    def head_options(self) -> dict:
        """The keyword arguments of :func:`sim.head.factory.make_head` (without ``fs``).

        ``radius_m`` goes to a measured layout only when the scenario gives it (it then
        replaces the fitted radius)."""
        radius = self.radius_m
        if ((self.measured_layout is not None or self.model == "mesh")
                and "radius_m" not in self.model_fields_set):
            radius = None
        return dict(model=self.model, layout=self.layout, positions_file=self.positions_file,
                    placement=self.placement, radius_m=radius,
                    mic_directions=self.mic_directions,
                    design_distance_m=self.design_distance_m, sofa_path=self.sofa_path,
                    sofa_interpolation=self.sofa_interpolation, mesh_path=self.mesh_path)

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
