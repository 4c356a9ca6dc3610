# Mission-length scaling, k = 2: visit l1..l2 of conf/spec/scaling_geometry.yaml in order.
defaults:
  - scaling_geometry
  - _self_

formula: "F (l1 & F (l2))"
initial_set:              # case I's ellipsoid shape, 1.4 m above l1's centre
  type: ellipsoid
  center: [0.5, 0.5, 2.9, 0.0, 0.0, 0.0]
  shape: [0.25, 0.25, 0.25, 0.0025, 0.0025, 0.0025]
