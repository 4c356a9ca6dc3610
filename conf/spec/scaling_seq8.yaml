# Mission-length scaling, k = 8: visit l1..l8 of conf/spec/scaling_geometry.yaml in order.
defaults:
  - scaling_geometry
  - _self_

formula: "F (l1 & F (l2 & F (l3 & F (l4 & F (l5 & F (l6 & F (l7 & F (l8))))))))"
initial_set:              # case I's ellipsoid shape, 1.4 m above l1's centre
  type: ellipsoid
  center: [0.5, 0.5, 2.9, 0.0, 0.0, 0.0]
  shape: [0.25, 0.25, 0.25, 0.0025, 0.0025, 0.0025]
