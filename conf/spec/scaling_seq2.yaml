# Mission-length scaling (issue 17, item 2), k = 2: visit l1..l2 of conf/spec/scaling_geometry.yaml in order.
defaults:
  - scaling_geometry
  - _self_

formula: "F (l1 & F (l2))"
initial_set:              # case I's ellipsoid shape, above the centre of the ring of regions
  type: ellipsoid
  center: [2.0, 2.0, 2.9, 0.0, 0.0, 0.0]
  shape: [0.25, 0.25, 0.25, 0.0025, 0.0025, 0.0025]
