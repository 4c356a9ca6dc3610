# @package _global_
# Controller-size scaling: xi2's recipe (same MPC expert, data and seed), 3x64 hidden ReLUs.
controller:
  name: xi2_3x64
  region: l2
fit:
  hidden: [64,64,64]
out_dir: experiments/scaling/controllers
