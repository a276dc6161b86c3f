# A scene file for `radarflow simulate hydra-scene --set scene=docs/scenes/around-corner.yaml`
# (format: docs/scenes.md). Global frame of SPEC section 1: the TI cascade stands at the origin
# facing +y; azimuths are the radar's (positive to its left, towards -x).
experiment: around-corner
description: a human outside the beam, one behind a drywall wall, one behind the radar; a metal cylinder in the beam
beams_deg: [0]
background: true                  # trial "bg": the empty room; hydra subtracts it in its multi-bounce stages
objects:                          # in every trial
  - {id: c1, kind: cylinder, range_m: 2.0, azimuth_deg: 0, role: reflector}
  - {id: wall, kind: wall, points: [[0.6, 0.1], [0.6, 1.5]], material: drywall, height: 2.5, role: clutter}
trials:                           # trial name -> the objects that trial adds
  beside: [{id: human, kind: human, range_m: 2.5, azimuth_deg: 40}]
  corner: [{id: human, kind: human, x: 1.5, y: 1.2}]
  behind: [{id: human, kind: human, range_m: 1.5, azimuth_deg: 150}]
