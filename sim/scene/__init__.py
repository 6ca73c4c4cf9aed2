"""From a validated :class:`~sim.scenario.Scenario` to heads, rooms, RIRs and mixtures.

A still scene is this module's; a moving one (head or sources on trajectories) is
:mod:`sim.scene.moving`'s.

Plain functions, used by ``sim.render``, ``sim.study``, ``sim.batch`` and the tests::

    sc = load_scenario("scenarios/two_speaker.yaml")
    head = build_head(sc)
    room = build_room(sc, head)
    scene = sc.scenes()[0]
    rirs = scene_rirs(sc, scene, room)          # {name: (N, T)}
    m = simulate_scene(sc, scene, quick=True)   # Mixture

Seeds (all derived with :func:`sim.scenario.derive_seed`, stable across processes):

* speech of a source: ``derive_seed(seed, "speech", source name)``; the target and
  the interferer therefore get different utterance orders even with the same spec
  (the built-in voices also have disjoint sentence sets), and a source keeps the
  same material in every scene of the study;
* mixture (mismatch draw and self-noise): ``derive_seed(seed, "mix")``, the same for
  every scene, so the microphones' mismatch is a property of the array, not of the
  scene;
* room (diffuse tail): ``seed`` itself, passed to ``HeadRoom``.

Source directivity: a source's ``directivity`` pattern (scenario ``sources[i].directivity``
or ``study.source_directivity``) becomes a :class:`sim.room.SourceDirectivity` (first-order
patterns) or a :class:`sim.radiation.source.RadiatingSource` (cap, loudspeaker, talker,
sofa) facing the head centre (or the given room-frame direction), through
:func:`sim.radiation.spec.make_directivity`; omni sources call ``room.rir(position)``
exactly as without directivity.
"""

from __future__ import annotations

import numpy as np

from sim.head.factory import make_head
from sim.radiation.source import RadiatingSource
from sim.radiation.spec import make_directivity
from sim.room import HeadRoom, SourceDirectivity
from sim.room.diffuse_field import field_images
from sim.scenario import HeadConfig, Scenario, SceneSpec, derive_seed
from sim.signals.mix import Mixture, mix
from sim.signals.speech import speech_signal

__all__ = ["build_head", "build_room", "scene_rirs", "simulate_scene", "source_directivity",
           "speech_seed", "with_noise_fields"]


def build_head(cfg, fs: int | None = None):
    """The head model of a scenario (or of its ``head`` section): the one head factory.

    Parameters
    ----------
    cfg : Scenario or HeadConfig
    fs : int, optional
        Sampling rate for a SOFA head; default the scenario's fs (16000 for a bare
        HeadConfig).

    Returns
    -------
    HeadModel
        ``RigidSphereHead`` (model ``sphere``), ``FreeFieldArray`` (``freefield``: the
        same microphone positions without the head) or ``SofaHead``, made by
        :func:`sim.head.factory.make_head` from :meth:`HeadConfig.head_options`; model
        ``mesh``: the BEM head, tabulated on ``sphere_grid(mesh_table_step_deg)``
        (:class:`sim.head.tabulated.TabulatedHead`: its first build solves the BEM,
        later ones read the cache) unless that is null. The
        sphere and free-field models give their transfer functions for a point source
        at ``design_distance_m`` (plane waves if null) unless a caller asks for
        another distance, as the room simulation does for every arrival.
    """
    if isinstance(cfg, Scenario):
        fs = cfg.fs if fs is None else fs
        cfg = cfg.head
    if not isinstance(cfg, HeadConfig):
        raise TypeError(f"build_head needs a Scenario or HeadConfig, got {type(cfg).__name__}")
    fs = 16000 if fs is None else fs
    head = make_head(**cfg.head_options(), fs=fs)
    if cfg.model == "mesh" and cfg.mesh_table_step_deg is not None:
        from sim.geometry import sphere_grid
        from sim.head.tabulated import TabulatedHead

        head = TabulatedHead(head, fs=fs, directions=sphere_grid(cfg.mesh_table_step_deg))
    if cfg.n_mics is not None and head.n_mics != cfg.n_mics:
        raise ValueError(f"head.n_mics: is {cfg.n_mics} but the {cfg.model} head has "
                         f"{head.n_mics} microphones")
    return head


def build_room(scenario: Scenario, head):
    """The :class:`sim.room.HeadRoom` of a scenario with ``head`` at its position."""
    r = scenario.room
    kwargs = dict(
        dimensions=None if r.dimensions_m is None else tuple(r.dimensions_m),
        mesh=r.mesh,
        t60=r.t60_s,
        absorption=r.absorption,
        scattering=r.scattering,
        air_absorption=r.air_absorption,
        head_position=np.asarray(scenario.head.position_m, dtype=float),
        head_rotation=scenario.head.rotation,
        fs=scenario.fs,
        engine=r.engine,
        max_order=r.max_order,
        seed=scenario.seed,
    )
    return HeadRoom(head, **kwargs)


def scene_rirs(scenario: Scenario, scene: SceneSpec, room) -> dict[str, np.ndarray]:
    """The (N, T) RIR of every source of ``scene`` (room coordinates), by name."""
    out = {}
    for src in scene.sources:
        pos = np.asarray(src.position_m, dtype=float)
        h = np.asarray(room.rir(pos, **_directivity_kw(src, room)), dtype=float)
        if h.ndim != 2:
            raise ValueError(f"room.rir returned shape {h.shape} for {src.name!r}; "
                             "expected (N, T)")
        out[src.name] = h
    return out


def source_directivity(src, head_position) -> SourceDirectivity | RadiatingSource | None:
    """The directivity a scene source's RIR is computed with (None: omni): a
    :class:`sim.room.SourceDirectivity` for the first-order patterns, a
    :class:`sim.radiation.source.RadiatingSource` for the frequency-dependent ones; a
    source without an explicit ``facing`` points at ``head_position``."""
    spec = getattr(src, "directivity_spec", None) or getattr(src, "directivity", "omni")
    return make_directivity(spec, src.position_m, head_position, src.facing)


def _directivity_kw(src, room) -> dict:
    # omni: call room.rir(position) exactly as before (any room object works)
    if getattr(src, "directivity", "omni") == "omni":
        return {}
    return {"directivity": source_directivity(src, room.head_position)}


def speech_seed(scenario: Scenario, source_name: str) -> int:
    """Seed of a source's speech: from the scenario seed and the source name."""
    return derive_seed(scenario.seed, "speech", source_name)


def simulate_scene(scenario: Scenario, scene: SceneSpec | int = 0, duration_s: float | None = None,
                   quick: bool = False, *, head=None, room=None,
                   rirs: dict[str, np.ndarray] | None = None) -> Mixture:
    """Simulate one scene: speech, RIRs, mixture.

    Parameters
    ----------
    scenario : Scenario
    scene : SceneSpec or int
        The scene (or its index in ``scenario.scenes()``).
    duration_s : float, optional
        Dry speech duration; default ``speech.quick_duration_s`` if ``quick`` else
        ``speech.duration_s``.
    quick : bool
    head, room, rirs : optional
        Already built objects to reuse (built from the scenario if omitted).

    Returns
    -------
    Mixture
        With ``roles`` of the scene; images keyed by source name. The scenario's
        ``noise:`` fields are images too (role ``"noise"``, keyed by their names), each
        at its ``level_db`` re the (first) target's image, mean power over the
        microphones (:mod:`sim.room.diffuse_field`; no microphone mismatch applied).
    """
    if not isinstance(scene, SceneSpec):
        scene = scenario.scene(int(scene))
    if duration_s is None:
        duration_s = (scenario.speech.quick_duration_s if quick
                      else scenario.speech.duration_s)
    if rirs is None:
        if room is None:
            head = head if head is not None else build_head(scenario)
            room = build_room(scenario, head)
        rirs = scene_rirs(scenario, scene, room)
    dry = {s.name: speech_signal(s.speech, scenario.fs, duration_s,
                                 seed=speech_seed(scenario, s.name))
           for s in scene.sources}
    h = scenario.head
    out = mix(dry, rirs, scenario.fs, levels_db=scene.levels_db,
              self_noise_snr_db=h.self_noise_snr_db, mismatch=h.mismatch,
              seed=derive_seed(scenario.seed, "mix"), roles=scene.roles)
    if scenario.noise:
        out = with_noise_fields(scenario, scene, out, head)
    return out


def with_noise_fields(scenario: Scenario, scene: SceneSpec, out: Mixture, head) -> Mixture:
    """``out`` with the scenario's diffuse noise fields added (images of role
    ``"noise"``), scaled re the first target's image (the study's level,
    :mod:`sim.evaluate.noise_fields`); the self-noise keeps its level."""
    head = head if head is not None else build_head(scenario)
    seeds = {f.name: derive_seed(scenario.seed, "noise_field", f.name) for f in scenario.noise}
    fields = field_images(head, scenario.noise, scenario.fs, out.n_samples, seeds)
    target = out.images[scene.targets[0].name]
    scale = float(np.sqrt(np.mean(target ** 2)))
    images, mixture, roles = dict(out.images), out.mixture.copy(), dict(out.roles)
    for name, y in fields.items():
        images[name] = scale * y
        mixture += images[name]
        roles[name] = "noise"
    return Mixture(mixture, images, out.noise, out.fs, roles, out.mic_gains)
