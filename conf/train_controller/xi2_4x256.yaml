# @package _global_
# Controller-size scaling: xi2's recipe (same MPC expert, data and seed), 4x256 hidden ReLUs.
controller:
  name: xi2_4x256
  region: l2
fit:
  hidden: [256,256,256,256]
out_dir: experiments/scaling/controllers
