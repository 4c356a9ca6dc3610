# Pass a small waypoint w just before l2, then reach l2 (the paper example's plane and controllers).
# xi2 (goal (5.1, 1.0)) moves every point one unit per step along x and puts it at y = 1.0 after one
# step. X0 is 2 wide along x, so the leading trajectories (x0 = 1.5) read l2 at step 3 (x = 4.5),
# before the trailing ones (x0 = -0.5) reach w at step 4 (x = 3.5): no common step has every
# trajectory past w and none in l2, so no time-triggered strategy exists. w is 1.6 long along x
# (shorter than X0, longer than one step's motion: no trajectory jumps over it). No controller targets w.
defaults:
  - paper_example
  - _self_

formula: "F (w & F l2)"
regions:
  w: {lo: [2.6, 0.5], hi: [4.2, 1.5]}
initial_set:
  type: ellipsoid
  center: [0.5, 1.0]
  shape: [1.0, 1.0]          # diagonal of Q: radius 1 in each direction
