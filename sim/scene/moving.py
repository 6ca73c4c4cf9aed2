"""One moving scene of a scenario with a ``motion`` section: schedule, images, mixture.

:func:`simulate_moving_scene` is :func:`sim.scene.simulate_scene` for a moving head
and moving sources: the same speech, levels, seeds, mismatch and self-noise
(:func:`sim.signals.mix.mix_images`), the images rendered along one pose schedule holding every
source of the scene (so the pose track lists them all), the scenario's ``noise:``
fields added as in the still scene (an isotropic field does not change as the head
moves).
"""

from __future__ import annotations

import numpy as np

from sim.motion.render import MovingRenderer
from sim.motion.schedule import PoseSchedule, pose_schedule
from sim.scenario import derive_seed
from sim.scene import build_head, build_room, speech_seed, with_noise_fields
from sim.signals.mix import Mixture, level, mix_images
from sim.signals.speech import speech_signal

__all__ = ["scene_schedule", "simulate_moving_scene"]


def scene_schedule(scenario, scene, n_samples: int, head_position) -> PoseSchedule:
    """The pose schedule of every source of ``scene`` over ``n_samples`` samples."""
    mo = scenario.motion
    h = scenario.head
    paths = {s.name: mo.source_path(s.name, s.position_m) for s in scene.sources}
    face = [n for n, m in mo.sources.items() if m.facing == "path" and n in paths]
    return pose_schedule(mo.head_motion(head_position), paths, n_samples, scenario.fs,
                         head_position_m=head_position,
                         base_angles_deg=(h.yaw_deg, h.pitch_deg, h.roll_deg),
                         face_along_path=face, **mo.schedule_kwargs())


def simulate_moving_scene(scenario, scene, quick: bool = False, *, duration_s=None,
                          room=None) -> tuple[Mixture, PoseSchedule]:
    """The mixture of a moving scene and its pose schedule.

    Images are ``len(dry) + T - 1`` samples long, as :func:`sim.signals.mix.mix` makes them
    (the schedule covers that length). ``room``: an already built ``HeadRoom``.
    """
    if scenario.motion is None:
        raise ValueError(f"scenario {scenario.name!r} has no 'motion' section")
    if duration_s is None:
        duration_s = (scenario.speech.quick_duration_s if quick
                      else scenario.speech.duration_s)
    if room is None:
        room = build_room(scenario, build_head(scenario))
    dry = {s.name: level(speech_signal(s.speech, scenario.fs, duration_s,
                                       seed=speech_seed(scenario, s.name)),
                         scene.levels_db.get(s.name, 0.0), s.name)
           for s in scene.sources}
    n = max(x.size for x in dry.values()) + room.n_samples - 1
    sch = scene_schedule(scenario, scene, n, np.asarray(room.head_position))
    rend = MovingRenderer(room)
    mo = scenario.motion
    images = {}
    for s in scene.sources:
        facing = "path" if s.name in mo.sources and mo.sources[s.name].facing == "path" \
            else s.facing
        spec = getattr(s, "directivity_spec", None) or getattr(s, "directivity", "omni")
        images[s.name] = rend.image(dry[s.name], sch, s.name, n_out=n, directivity=spec,
                                    facing=facing)
    h = scenario.head
    mixture = mix_images(images, scenario.fs, self_noise_snr_db=h.self_noise_snr_db,
                         mismatch=h.mismatch, seed=derive_seed(scenario.seed, "mix"),
                         roles=scene.roles)
    if scenario.noise:
        mixture = with_noise_fields(scenario, scene, mixture, room.head)
    return mixture, sch
