# @package _global_
# xi2's recipe (same MPC expert, data and seed) with tanh hidden layers and a tanh output scaled to the input bounds.
controller:
  name: xi2_tanh
  region: l2
fit:
  activation: tanh
  output_scaling: true
