# The two-speaker study's room, head and speech with the scenes of a user's own scene
# generator (examples/plugin_scenes.py): three talkers (a target ahead, two on a ring
# of 1.5 m, 45 and 90 deg off the target) and a diffuse babble floor 10 dB below it.
#   python -m sim.run examples/plugin_scenes.yaml --quick
# Reference of every key: scenarios/README.md (`scene_generator`, `plugins`, `noise`).
name: plugin_scenes
fs: 16000
seed: 2017
plugins: [plugin_scenes.py]   # relative to this file; or an importable module name
scene_generator:
  name: talker_ring
  params: {n_talkers: 2, radius_m: 1.5, offsets_deg: [45.0, 90.0]}

room:
  dimensions_m: [6.0, 5.0, 3.0]
  t60_s: 0.4
  engine: hybrid
  air_absorption: false

head:
  model: sphere
  radius_m: 0.0875
  position_m: [2.8, 2.2, 1.2]

speech:
  target: builtin:slt
  interferer: builtin:rms
  duration_s: 60.0
  quick_duration_s: 4.0

study:
  repetitions: 1            # the grid's keys (target_azimuths_deg ...) are the grid's own

noise:
  - name: babble
    kind: babble
    level_db: -10.0

beamformer:
  methods: [rlsfi_2d, lcmv]

metrics: [fwsegsnr, si_sdr]
