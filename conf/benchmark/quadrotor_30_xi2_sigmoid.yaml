# quadrotor_30_xi2 under xi2_sigmoid (xi2's recipe with sigmoid hidden layers and a tanh output scaled to the input
# bounds, 6-30-30-3-3, experiments/uav/controllers/xi2_sigmoid.onnx): X0 a position box of half-width 0.5 about
# case I's start, velocities 0 +- 0.01, 30 steps.
name: quadrotor_30_xi2_sigmoid
system:
  _target_: nnltl.problem.plant.quadrotor
  dt: 0.1
controller: experiments/uav/controllers/xi2_sigmoid.onnx
initial_set: {type: box, center: [3.5, 3.5, 2.9, 0.0, 0.0, 0.0], radius: [0.5, 0.5, 0.5, 0.01, 0.01, 0.01]}
steps: 30
dims: [0, 1, 2]           # positions
reference: null           # no published reference: error and width ratios against the sampled boxes
