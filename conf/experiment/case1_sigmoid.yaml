# @package _global_
# UAV case study 1 with the sigmoid controllers xi1_sigmoid, xi2_sigmoid (conf/controllers/uav_sigmoid.yaml).
defaults:
  - override /system: quadrotor
  - override /controllers: uav_sigmoid
  - override /spec: case1
  - override /reach: lp

name: case1_sigmoid
horizon_cap: 60
