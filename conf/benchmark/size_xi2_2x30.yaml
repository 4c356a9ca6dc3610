# Controller-size scaling, and the base of size_xi2_* and horizon_xi2: the shipped
# 6-30-30-3 xi2 (experiments/uav/controllers/xi2.onnx) on the 6-D quadrotor of the UAV case studies
# from case I's initial ellipsoid (conf/spec/case1.yaml: position radius 0.5 about [3.5, 3.5, 2.9],
# velocity radius 0.05), positions compared.
name: size_xi2_2x30
system:
  _target_: nnltl.problem.plant.quadrotor
  dt: 0.1
controller: experiments/uav/controllers/xi2.onnx
initial_set:
  type: ellipsoid
  center: [3.5, 3.5, 2.9, 0.0, 0.0, 0.0]
  shape: [0.25, 0.25, 0.25, 0.0025, 0.0025, 0.0025]
steps: 30
dims: [0, 1, 2]           # positions
reference: null           # error and width ratios against the sampled boxes
