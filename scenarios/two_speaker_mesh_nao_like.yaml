# The two-speaker study (Barfuss et al., HSCMA 2017) with the study's EARS microphones
# on a head of another shape, by the boundary element method (sim.head.mesh.MeshHead):
# the shipped mesh nao_like, a rounded head of the NAO's size (an ellipsoid of half-axes
# 61 x 59 x 56 mm, 720 triangles)
# (tools/make_meshes.py, docs/bem_head.md). The BEM head is tabulated once on the 5 deg
# design grid at 1.1 m (head.mesh_table_step_deg, sim.head.tabulated) and cached; the
# room then sees every arrival at 1.1 m, as with a measured head. Everything else is
# two_speaker.yaml, so the reports compare line by line (python -m sim.study.heads).
name: two_speaker_mesh_nao_like
fs: 16000            # Hz, the study's sampling rate
seed: 2017           # drives speech order, self-noise, mic mismatch and the diffuse tail

room:
  # A mid-sized shoebox lab room, 6.0 m x 5.0 m x 3.0 m (V = 90 m^3, S = 126 m^2): the
  # size of a typical university acoustics lab; large enough for 1 m source circles
  # with > 1 m to every wall, small enough that T60 = 0.4 s needs a plausible mean
  # (Sabine) absorption of 0.29, i.e. a lightly treated room.
  dimensions_m: [6.0, 5.0, 3.0]
  t60_s: 0.4         # reverberation time the walls' absorption is fitted to (Sabine)
  engine: hybrid       # image sources for the early part + ray-traced diffuse tail
  # max_order: null  # image-source order; null lets sim.room choose from the T60
  air_absorption: false

head:
  model: mesh        # the BEM head of a mesh (sim.head.mesh)
  mesh_path: nao_like  # a shipped mesh (sim/data/meshes/nao_like.stl)
  layout: ears       # the study's EARS microphones, each projected onto the mesh
  # Head centre at sitting/standing-robot height 1.2 m, slightly off the room's
  # centre lines (x = 2.8 m of 6, y = 2.2 m of 5) so that opposite walls do not give
  # coincident reflections. Facing +y (yaw 0), the frontal half circle of 1 m reaches
  # x = 1.8..3.8 m and y = 2.2..3.2 m; the raised interferers sit at z = 1.5 m. All
  # sources are >= 1.5 m from every wall.
  position_m: [2.8, 2.2, 1.2]
  yaw_deg: 0.0       # 0 = facing +y; positive turns the face to the left (-x)
  pitch_deg: 0.0
  roll_deg: 0.0
  self_noise_snr_db: null   # no sensor self-noise in the reference study
  mismatch: null            # ideal, matched microphones

speech:
  # Two clearly different built-in flite voices (sim.signals.speech.builtin_voices()):
  # slt = female US English, rms = male US English; disjoint GRID sentence sets.
  # The study itself draws from the pool `voices` (sim/signals/speech_draw.py): every
  # repetition its own pair of talkers (at random, distinct within the repetition)
  # and its own utterances (no utterance spoken by two repetitions), so the intervals
  # over the repetitions cover the talker and the sentences; who says what is in
  # speech_manifest.csv. target/interferer serve single renders (sim.render).
  target: builtin:slt
  interferer: builtin:rms
  voices: [builtin:slt, builtin:rms, builtin:awb, builtin:kal16]
  duration_s: 366.0        # as in the study: 200 GRID utterances per source
  quick_duration_s: 15.0   # for --quick runs

study:
  # The reference grid (head frame). Target on a horizontal circle of 1 m at head
  # height over the frontal half plane (0 = right, 90 = straight ahead, 180 = left).
  target_azimuths_deg: [0, 30, 60, 90, 120, 150, 180]
  target_theta_deg: 90.0
  target_distance_m: 1.0
  # Interferers in between the target positions, 1 m horizontal distance, either at
  # head height (theta 90) or raised: at theta 73.3 deg the interferer sits
  # 1.0 / tan(73.3 deg) = 0.30 m above the head centre (1.044 m away).
  interferer_azimuths_deg: [15, 45, 75, 105, 135, 165]
  interferer_theta_deg: [90.0, 73.3]
  interferer_horizontal_distance_m: 1.0
  target_level_db: 0.0       # equal power at the source
  interferer_level_db: 0.0
  # 7 target azimuths x 2 interferer heights x 6 interferer azimuths = 84 scenes.
  # Three runs of the grid, each with its own seed (speech material, diffuse tail):
  # every reported figure carries the 95 % t interval over them (sim/stats.py).
  repetitions: 3
  # A --quick run (15 s of speech) runs 8: the talker pair drawn per repetition moves
  # the 1-D gain by about 1.2 dB (sd), whatever the speech's length, and 8 are the
  # fewest whose median half-width stays under the calibration check's 0.6 dB in
  # nearly every simulated check (97 %; 6: 77 %; tools/calibration.py --simulate,
  # docs/measurements.md). Eight seeds of 8 held 91.5 % (criterion 88-99.5 %).
  quick_repetitions: 8
  reference: image     # fwSegSNR / SI-SDR reference: the target's image in the channel

beamformer:
  methods: [rlsfi_1d, rlsfi_2d]  # beamforming.METHODS; 1-D: ring grid, 2-D: sphere grid
  wng_db: -20.0        # white-noise-gain constraint
  fir_length: 1024     # FIR filter length L in taps
  beamwidth_deg: 20.0  # main-lobe width of the desired response
  grid_step_deg: 5.0   # design grid step (ring: 72 directions, sphere: 2522)

metrics: [fwsegsnr, si_sdr]
