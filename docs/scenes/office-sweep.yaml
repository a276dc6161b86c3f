# A second example scene (format: docs/scenes.md): a beam sweep, two reflectors, a drywall back wall,
# and people outside the swept sector, two of them at once in trial "two".
#   radarflow simulate hydra-scene --set scene=docs/scenes/office-sweep.yaml --out raw/office
#   radarflow ingest raw/office/experiment.yaml && radarflow run hydra --experiment office-sweep
# Global frame of SPEC section 1: the TI cascade at the origin facing +y; azimuths are the radar's
# (positive to its left, towards -x).
experiment: office-sweep
description: TX sweep -15..15 deg over a trashcan and a metal pole; people at 45-70 deg outside the sector
beams_deg: "-15:15:5"             # 7 beams
background: true                  # trial "bg": the empty room, subtracted in the multi-bounce stages
objects:
  - {id: can, kind: trashcan, range_m: 2.2, azimuth_deg: -8, role: reflector}
  - {id: pole, kind: cylinder, range_m: 2.8, azimuth_deg: 10, role: reflector}
  - {id: backwall, kind: wall, points: [[-3, 5.5], [3, 5.5]], material: drywall, role: clutter}
trials:
  left: [{id: h1, kind: human, range_m: 2.6, azimuth_deg: 55}]
  right: [{id: h1, kind: human, range_m: 3.2, azimuth_deg: -60}]
  two: [{id: h1, kind: human, range_m: 2.0, azimuth_deg: 50}, {id: h2, kind: human, range_m: 3.5, azimuth_deg: -45}]
  near: [{id: h1, kind: human, range_m: 1.4, azimuth_deg: -70}]
