# The simulated stage (config/sim-stage.yaml) with the MakeHuman base mesh as the toon figure
# instead of the procedural performer: `toonstaged --config config/characters/makehuman.yaml`.
# The mesh is bare (no skeleton, no weights): it is fitted to the pose skeleton's rest pose
# (upright, facing +Z, scaled to its height, arms and legs onto the mesh's A-pose) and bound with
# heat weights, cached in daemon.cache_directory. Its file is the copy in tests/data (CC0,
# provenance in tests/data/README.md), so this example runs from a source tree.
# The character keys: docs/configuration.md, character.
stage:
  name: sim-stage-makehuman

markers:
  backend: hub-emulator      # speaks the hub's wire bytes into the real decoder
  rate_hz: 120
  noise_mm: 0.5
  dropout: 0.0

cameras:                     # a ring of four simulated cameras looking at the performer
  - {name: cam0, backend: sim, width: 640, height: 480, fps: 30, triggered: true}
  - {name: cam1, backend: sim, width: 640, height: 480, fps: 30, triggered: true}
  - {name: cam2, backend: sim, width: 640, height: 480, fps: 30, triggered: true}
  - {name: cam3, backend: sim, width: 640, height: 480, fps: 30, triggered: true}

sync:
  backend: sim
  rate_hz: 30                # camera trigger rate; every 4th marker frame

performer:
  seconds: 30
  seed: 1

character:
  file: ../../tests/data/mesh/makehuman_base.obj
  group: body                # the skin; the other groups are MakeHuman's fitting helpers
  joint_map: auto            # the pose skeleton is the rig: same names
  up_axis: y
  facing: auto               # the feet point +Z
  scale: 0                   # decimetres in the file: fitted to the pose skeleton's height
  cage: humanoid             # for surface.exaggeration: cage

pipeline:
  queue_depth: 8

filter:
  mode: review
  sigma_s: 0.05
  amplitude: 1.0

stretch:                     # §3.2 (the defaults, shared with `toonstage stretch`)
  effector_weight: 1.0       # cartoon-filtered end-effector targets
  elongation_gain: 0.03      # elongation along the bone per unit of limb speed, seconds

appearance:
  beta: 0.35
  mu: 0.3

render:
  width: 1280
  height: 720
  fps: 30
  toon_map: ["#0b1030", "#1d3c9c", "#4f86f7", "#b8d4ff"]   # the paper's blue-to-black map
  outline: true

monitor:
  bind: 127.0.0.1
  port: 8080

osc:
  enabled: true
  host: 127.0.0.1
  port: 9000

recorder:
  autostart: false
  video: avi
