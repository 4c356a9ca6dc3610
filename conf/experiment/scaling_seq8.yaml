# @package _global_
# Mission-length scaling, k = 8 regions in order (experiments/scaling/README.md).
defaults:
  - override /system: quadrotor
  - override /controllers: scaling_seq
  - override /spec: scaling_seq8
  - override /reach: lp
  - override /dfa: progression

name: scaling_seq8
horizon_cap: 60
plots:
  enabled: false
