"""The ``motion`` section: a moving head and moving sources (see ``scenarios/README.md``).

Each head angle (``yaw_deg``, ``pitch_deg``, ``roll_deg``, added to the head section's
static orientation) is a number (constant), a sinusoid ``{amplitude_deg, period_s,
phase_deg, offset_deg}`` or waypoints ``{times_s, values_deg, interpolation}``. The
head centre may follow a ``path``; a source may follow a ``path`` (room coordinates,
``positions_m``, or relative to its scene position, ``offsets_m``), given at
``times_s`` or walked at ``speed_m_s``; directional sources face the head or along
their path (``facing``). :meth:`MotionConfig.head_motion` and
:meth:`MotionConfig.source_path` build the :mod:`sim.motion.trajectory` models.
Without a ``motion`` section the scene is static.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Discriminator, Field, Tag, field_validator, model_validator

from beamforming.registry import METHODS, polynomial_method_names
from sim.limits import CLEARANCE_M, SOURCE_WALL_MARGIN_M
from sim.motion.schedule import (
    DEFAULT_ANGLE_STEP_DEG,
    DEFAULT_MAX_HOP_S,
    DEFAULT_MOVE_STEP_M,
    DEFAULT_TAIL_MOVE_STEP_M,
)
from sim.motion.trajectory import Constant, HeadMotion, Path, Sinusoid, Waypoints
from sim.scenario.errors import Problems
from sim.scenario.fields import Section, finite, point
from sim.scenario.study import localiser_name

__all__ = ["SinusoidConfig", "WaypointsConfig", "PathConfig", "HeadMotionConfig",
           "SourceMotionConfig", "MotionConfig", "STEERINGS", "motion_problems"]

#: The steerings a moving study evaluates (how its beamformers follow the look,
#: sim.motion.steering); the first two are the
#: default (``polynomial`` needs polynomial methods); ``follow_estimate`` steers (bank,
#: or polynomial for a polynomial method) towards the tracked estimate (sim.study.follow).
STEERINGS = ("fixed", "bank", "polynomial", "follow_estimate")
#: Longest trajectory time a scenario may give, s (a day: anything longer is a typo).
_MAX_TIME_S = 86400.0
_ABS_DEG = 3600.0


def _times(v):
    if not v:
        raise ValueError("must list at least one time in s")
    bad = [((i,), f"must be a finite time in [0, {_MAX_TIME_S:g}] s (got {x!r})")
           for i, x in enumerate(v) if not (math.isfinite(x) and 0 <= x <= _MAX_TIME_S)]
    if bad:
        raise Problems(bad)
    if any(b <= a for a, b in zip(v, v[1:])):
        raise ValueError(f"must be strictly increasing (got {v})")
    return [float(x) for x in v]


def _angle(v, what="angle"):
    if not (math.isfinite(v) and abs(v) <= _ABS_DEG):
        raise ValueError(f"{what} must be finite and within +-{_ABS_DEG:g} deg (got {v!r})")
    return float(v)


class SinusoidConfig(Section):
    """``offset_deg + amplitude_deg * sin(2 pi t / period_s + phase_deg)``."""

    amplitude_deg: float
    period_s: float = Field(gt=0, le=_MAX_TIME_S)
    phase_deg: float = 0.0
    offset_deg: float = 0.0

    @field_validator("amplitude_deg", "phase_deg", "offset_deg")
    @classmethod
    def _deg(cls, v):
        return _angle(v)

    def model(self) -> Sinusoid:
        return Sinusoid(self.amplitude_deg, self.period_s, self.phase_deg, self.offset_deg)


class WaypointsConfig(Section):
    """Angles at times; ``interpolation`` linear, smooth (PCHIP) or step."""

    times_s: list[float]
    values_deg: list[float]
    interpolation: Literal["linear", "smooth", "step"] = "linear"

    @field_validator("times_s")
    @classmethod
    def _t(cls, v):
        return _times(v)

    @field_validator("values_deg")
    @classmethod
    def _v(cls, v):
        return [_angle(x) for x in v]

    @model_validator(mode="after")
    def _same_length(self):
        if len(self.values_deg) != len(self.times_s):
            raise Problems([(("values_deg",), f"needs one angle per time: {len(self.times_s)} "
                             f"times, {len(self.values_deg)} values")])
        return self

    def model(self) -> Waypoints:
        return Waypoints(tuple(self.times_s), tuple(self.values_deg), self.interpolation)


def _angle_kind(v):
    """Which form an angle is given in: a number, a sinusoid or waypoints."""
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return "constant"
    if isinstance(v, dict):
        if "times_s" in v or "values_deg" in v:
            return "waypoints"
        if "amplitude_deg" in v or "period_s" in v:
            return "sinusoid"
    if isinstance(v, (SinusoidConfig, WaypointsConfig)):
        return "sinusoid" if isinstance(v, SinusoidConfig) else "waypoints"
    return None


#: An angle: a number (deg), a sinusoid or waypoints (one error line for a bad one).
Angle = Annotated[
    Annotated[float, Tag("constant")] | Annotated[SinusoidConfig, Tag("sinusoid")]
    | Annotated[WaypointsConfig, Tag("waypoints")],
    Discriminator(_angle_kind, custom_error_type="angle_form",
                  custom_error_message="must be a number (deg), a sinusoid {amplitude_deg, "
                  "period_s, phase_deg, offset_deg} or waypoints {times_s, values_deg, "
                  "interpolation}")]


def _angle_model(v):
    if isinstance(v, (int, float)):
        return Constant(float(v))
    return v.model()


class PathConfig(Section):
    """Waypoints of a path: ``positions_m`` (room frame) or ``offsets_m`` (from the
    scene position), at ``times_s`` or walked at ``speed_m_s`` from ``start_s``."""

    positions_m: list[list[float]] | None = None
    offsets_m: list[list[float]] | None = None
    times_s: list[float] | None = None
    speed_m_s: float | None = Field(None, gt=0, le=20.0)
    start_s: float = Field(0.0, ge=0, le=_MAX_TIME_S)
    interpolation: Literal["linear", "smooth", "step"] = "linear"

    @field_validator("positions_m", "offsets_m")
    @classmethod
    def _points(cls, v):
        if v is None:
            return v
        if not v:
            raise ValueError("must list at least one [x, y, z] point in m")
        return [point(p) for p in v]

    @field_validator("times_s")
    @classmethod
    def _t(cls, v):
        return None if v is None else _times(v)

    @model_validator(mode="after")
    def _form(self):
        pts = self.positions_m if self.positions_m is not None else self.offsets_m
        if (self.positions_m is None) == (self.offsets_m is None):
            raise Problems([((), "give either positions_m (room frame) or offsets_m "
                             "(relative to the scene position), not both or neither")])
        if (self.times_s is None) == (self.speed_m_s is None):
            raise Problems([((), "give either times_s (one per point) or speed_m_s")])
        if self.times_s is not None and len(self.times_s) != len(pts):
            raise Problems([(("times_s",), f"needs one time per point: {len(pts)} points, "
                             f"{len(self.times_s)} times")])
        if self.speed_m_s is not None:
            if len(pts) < 2:
                raise Problems([((), "a path walked at speed_m_s needs at least two points")])
            if any(a == b for a, b in zip(pts, pts[1:])):
                raise Problems([((), "consecutive points of a path walked at speed_m_s "
                                 "must differ")])
            if self.interpolation != "linear":
                raise Problems([(("interpolation",), "a path walked at speed_m_s is "
                                 "linear (omit interpolation)")])
        return self

    def model(self, origin=None) -> Path:
        """The :class:`~sim.motion.trajectory.Path`; ``origin`` (room frame, m) is what
        ``offsets_m`` are relative to."""
        if self.positions_m is not None:
            pts = np.asarray(self.positions_m, dtype=float)
        else:
            if origin is None:
                raise ValueError("offsets_m need the scene position they are relative to")
            pts = np.asarray(origin, dtype=float)[None] + np.asarray(self.offsets_m, float)
        if self.speed_m_s is not None:
            return Path.from_speed(pts, self.speed_m_s, self.start_s)
        return Path(tuple(self.times_s), tuple(map(tuple, pts.tolist())), self.interpolation)

    def waypoints(self, origin) -> np.ndarray:
        """The waypoints (P, 3) in the room frame (for the geometry checks)."""
        return np.asarray(self.model(origin).positions_m)


class HeadMotionConfig(Section):
    """The head's angles over time (added to ``head``'s) and an optional path."""

    yaw_deg: Angle = 0.0
    pitch_deg: Angle = 0.0
    roll_deg: Angle = 0.0
    path: PathConfig | None = None

    @field_validator("yaw_deg", "pitch_deg", "roll_deg", mode="after")
    @classmethod
    def _const(cls, v):
        return _angle(v) if isinstance(v, float) else v


class SourceMotionConfig(Section):
    """A moving source: its path and where a directional source faces."""

    path: PathConfig
    facing: Literal["head", "path"] = "head"


class MotionConfig(Section):
    """The ``motion`` section."""

    head: HeadMotionConfig = Field(default_factory=HeadMotionConfig)
    sources: dict[str, SourceMotionConfig] = Field(default_factory=dict)
    steering: list[Literal["fixed", "bank", "polynomial", "follow_estimate"]] = Field(
        default_factory=lambda: list(STEERINGS[:2]))
    follow_method: str = "srp_phat"       # a localiser of sim.localize.LOCALIZERS
    follow_frame_s: float = Field(0.25, gt=0, le=2.0)
    follow_hop_s: float = Field(0.125, gt=0, le=2.0)
    bank_step_deg: float = Field(5.0, gt=0, le=90)
    max_angle_step_deg: float = Field(DEFAULT_ANGLE_STEP_DEG, gt=0, le=45)
    max_move_step_m: float = Field(DEFAULT_MOVE_STEP_M, gt=0, le=1.0)
    max_hop_s: float = Field(DEFAULT_MAX_HOP_S, gt=0, le=10.0)
    tail_move_step_m: float = Field(DEFAULT_TAIL_MOVE_STEP_M, gt=0, le=10.0)
    frame_s: float = Field(0.5, gt=0, le=60.0)

    @field_validator("steering")
    @classmethod
    def _steering(cls, v):
        if not v:
            raise ValueError(f"must list at least one of {', '.join(STEERINGS)}")
        if len(set(v)) != len(v):
            raise ValueError(f"the steerings must be distinct (got {v})")
        return v

    @field_validator("follow_method")
    @classmethod
    def _follow_method(cls, v):
        return localiser_name(v)

    @field_validator("bank_step_deg", "max_angle_step_deg", "max_move_step_m", "max_hop_s",
                     "tail_move_step_m", "frame_s", "follow_frame_s", "follow_hop_s")
    @classmethod
    def _finite(cls, v):
        return finite(v)

    def head_motion(self, head_position) -> HeadMotion:
        """The head's :class:`~sim.motion.trajectory.HeadMotion`; a path's offsets are
        relative to the static ``head_position``."""
        h = self.head
        path = None if h.path is None else h.path.model(head_position)
        return HeadMotion(_angle_model(h.yaw_deg), _angle_model(h.pitch_deg),
                          _angle_model(h.roll_deg), path)

    def source_path(self, name: str, position) -> Path:
        """The path of source ``name`` (a fixed one at ``position`` if it does not move)."""
        m = self.sources.get(name)
        return Path.fixed(position) if m is None else m.path.model(position)

    def schedule_kwargs(self) -> dict:
        """The step limits for :func:`sim.motion.schedule.pose_schedule`."""
        return dict(max_angle_step_deg=self.max_angle_step_deg,
                    max_move_step_m=self.max_move_step_m, max_hop_s=self.max_hop_s,
                    tail_move_step_m=self.tail_move_step_m)


def motion_problems(sc) -> list:
    """Problems ``[(location, message)]`` of a scenario's ``motion`` section against its
    scenes: polynomial steering with polynomial methods (registered with ``polynomial``)
    only, moving
    sources that exist, head and source paths inside the room (at the waypoints: a
    linear or PCHIP path between points inside a shoebox stays inside) and never inside
    the head (sampled every 10 ms)."""
    mo = sc.motion
    problems = []
    if "polynomial" in mo.steering:
        other = [m for m in sc.beamformer.names if not METHODS[m].is_polynomial]
        if other:
            problems.append((("motion", "steering"), (
                f"steering 'polynomial' needs polynomial methods only ("
                f"{', '.join(polynomial_method_names())}); beamformer.methods also lists "
                f"{', '.join(other)}: remove 'polynomial' or those methods")))
    if sc.study is not None and sc.study.looks != ["oracle"]:
        problems.append((("study", "looks"), (
            "a moving study steers by motion.steering; leave study.looks out and list "
            "'follow_estimate' in motion.steering to steer from estimates")))
    scenes = sc._expand()
    names = {s.name for scene in scenes for s in scene.sources}
    for name in mo.sources:
        if name not in names:
            problems.append((("motion", "sources", name), f"no source named {name!r} in the "
                             f"scenes (sources: {', '.join(sorted(names))})"))
    dims = sc.room.dimensions_m
    head = np.asarray(sc.head.position_m, dtype=float)
    r = sc.head.radius_m
    if dims is None:
        if mo.head.path is not None or mo.sources:
            problems.append((("motion",), "paths need a shoebox room (dimensions_m)"))
        return problems
    L = np.asarray(dims, dtype=float)
    hpath = mo.head.path.model(head) if mo.head.path is not None else None
    if hpath is not None:
        P = np.asarray(hpath.positions_m)
        bad = np.any((P < r + CLEARANCE_M) | (P > L - r - CLEARANCE_M), axis=1)
        for i in np.nonzero(bad)[0]:
            problems.append((("motion", "head", "path", i), (
                f"head centre {P[i].tolist()} m is closer than the head radius {r:g} m + "
                f"{CLEARANCE_M:g} m to a wall")))
    seen = set()
    for scene in scenes:
        for s in scene.sources:
            if s.name not in mo.sources:
                continue
            path = mo.sources[s.name].path.model(s.position_m)
            P = np.asarray(path.positions_m)
            m = SOURCE_WALL_MARGIN_M
            for i in np.nonzero(np.any((P < m) | (P > L - m), axis=1))[0]:
                msg = (("motion", "sources", s.name, "path", i),
                       f"source {s.name!r} of scene {scene.label} at {np.round(P[i], 3).tolist()}"
                       f" m is outside the room (every coordinate in [{m:g}, L - {m:g}] m)")
                if msg[1] not in seen:
                    seen.add(msg[1])
                    problems.append(msg)
            t = np.arange(0.0, max(path.times_s[-1], 0.0) + 0.01, 0.01)
            hp = hpath.position(t) if hpath is not None else head[None]
            d = np.linalg.norm(path.position(t) - hp, axis=1)
            if d.min() <= r + CLEARANCE_M:
                k = int(np.argmin(d))
                msg = f"source {s.name!r} of scene {scene.label} passes through the head " \
                      f"({d[k]:.3f} m from its centre at t = {t[k]:.2f} s)"
                if msg not in seen:
                    seen.add(msg)
                    problems.append((("motion", "sources", s.name, "path"), msg))
    return problems
