# @package _global_
# xi1's recipe (same MPC expert, data and seed) with sigmoid hidden layers and a tanh output scaled to the input bounds.
controller:
  name: xi1_sigmoid
  region: l1
fit:
  activation: sigmoid
  output_scaling: true
