# @package _global_
# Controller-size scaling: xi2_3x64's recipe (same MPC expert, data, seed and size) with weight decay
# 1e-3 (Adam's L2 penalty), which keeps the weights small: a controller that linear relaxations bound tightly.
controller:
  name: xi2_3x64_wd
  region: l2
fit:
  hidden: [64,64,64]
  weight_decay: 1.0e-3
out_dir: experiments/scaling/controllers
