# @package _global_
# UAV case study 1 with the sigmoid controllers xi1_sigmoid, xi2_sigmoid (conf/controllers/uav_sigmoid.yaml).
defaults:
  - override /system: quadrotor
  - override /controllers: uav_sigmoid
  - override /spec: case1
  - override /reach: lp

name: case1_sigmoid
horizon_cap: 60
# 128 pieces of X0, as case1_tanh: on the benchmark quadrotor_30_xi2_sigmoid lp stays within 1.5x of the sampled
# widths over 30 steps from 64 pieces on (experiments/README.md); at the default 16 the sets diverge.
reach:
  budget: 128
