# @package _global_
# UAV case study 1 with the tanh controllers xi1_tanh, xi2_tanh (conf/controllers/uav_tanh.yaml).
defaults:
  - override /system: quadrotor
  - override /controllers: uav_tanh
  - override /spec: case1
  - override /reach: lp

name: case1_tanh
horizon_cap: 60
# 128 pieces of X0: what lp needs to stay within 1.5x of the sampled widths over 30 steps on the benchmark
# quadrotor_30_xi2_tanh (experiments/README.md); at the default 16 the sets of an S-shaped controller diverge.
reach:
  budget: 128
