"""An example plugin: a user's own scene generator, registered from outside the package.

List it in a scenario (``plugins: [plugin_scenes.py]``) and select it with
``scene_generator: {name: talker_ring, params: {...}}``: every scene of the study (and
of ``python -m sim.render`` / ``python -m sim.localize scenes``) then comes from it
instead of the paper's grid. See ``examples/plugin_scenes.yaml``.

* ``talker_ring``: a target straight ahead (azimuth 90 deg, 1 m) and ``n_talkers``
  interferers on a horizontal ring of ``radius_m`` around the head, evenly spaced from
  ``offset`` to ``360 - offset`` deg away from the target; one scene per offset of
  ``offsets_deg``. The interferers speak in the voices of ``voices`` in turn.
"""

from sim.scenario import SceneSpec, place_source, register_scene_generator


@register_scene_generator("talker_ring", description="a target ahead and n interferers "
                          "evenly spaced on a ring, one scene per angular offset")
def talker_ring(scenario, n_talkers=2, radius_m=1.5, offsets_deg=(45.0, 90.0),
                voices=("builtin:rms", "builtin:awb")):
    scenes = []
    for off in offsets_deg:
        spacing = (360.0 - 2.0 * off) / max(n_talkers - 1, 1)
        target = place_source(scenario, "target", "target", 90.0, distance_m=1.0)
        others = [place_source(scenario, f"talker{k + 1}", "interferer",
                               90.0 + off + k * spacing, distance_m=radius_m,
                               speech=voices[k % len(voices)])
                  for k in range(n_talkers)]
        scenes.append(SceneSpec(len(scenes), f"offset{off:g}", (target, *others)))
    return scenes
