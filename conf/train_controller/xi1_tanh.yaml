# @package _global_
# xi1's recipe (same MPC expert, data and seed) with tanh hidden layers and a tanh output scaled to the input bounds.
controller:
  name: xi1_tanh
  region: l1
fit:
  activation: tanh
  output_scaling: true
