# @package _global_
# UAV case study 1 with the tanh controllers xi1_tanh, xi2_tanh (conf/controllers/uav_tanh.yaml).
defaults:
  - override /system: quadrotor
  - override /controllers: uav_tanh
  - override /spec: case1
  - override /reach: lp

name: case1_tanh
horizon_cap: 60
