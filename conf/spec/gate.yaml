# A gate on the way to l2 that no controller targets: fly through it, then reach l2 (case I's X0).
# The gate is a slab across the whole workspace, 0.25 m thick along x: thinner than X0 (1 m across), so
# no reach set is ever inside it, and thicker than one step's motion (at most 0.1 m at 1 m/s), so no
# trajectory can jump over it.
defaults:
  - uav_geometry
  - _self_

formula: "F (gate & F l2)"
regions:
  gate: {lo: [2.7, -1.0, -1.0], hi: [2.95, 5.0, 5.0], dims: [0, 1, 2]}
initial_set:
  type: ellipsoid
  center: [3.5, 3.5, 2.9, 0.0, 0.0, 0.0]
  shape: [0.25, 0.25, 0.25, 0.0025, 0.0025, 0.0025]   # diag: position radius 0.5, velocity radius 0.05
