# 6-D quadrotor of Reach-SDP with a 6-30-30-3 ReLU controller (a saturated linear feedback, see
# experiments/benchmarks/quadrotor_30/README.md), X0 = a position box of half-width 0.5, 30 steps.
name: quadrotor_30
system:
  _target_: nnltl.problem.plant.quadrotor
  dt: 0.1
controller: experiments/benchmarks/quadrotor_30/controller.onnx
initial_set: {type: box, center: [4.0, -4.0, 2.0, 0.0, 0.0, 0.0], radius: [0.5, 0.5, 0.5, 0.01, 0.01, 0.01]}
steps: 30
dims: [0, 1, 2]           # positions
reference: null           # no published reference: error and width ratios against the sampled boxes
