# @package _global_
# Controller-size scaling: xi2's recipe (same MPC expert, data and seed), 4x128 hidden ReLUs.
controller:
  name: xi2_4x128
  region: l2
fit:
  hidden: [128,128,128,128]
out_dir: experiments/scaling/controllers
