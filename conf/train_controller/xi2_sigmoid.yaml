# @package _global_
# xi2's recipe (same MPC expert, data and seed) with sigmoid hidden layers and a tanh output scaled to the input bounds.
controller:
  name: xi2_sigmoid
  region: l2
fit:
  activation: sigmoid
  output_scaling: true
