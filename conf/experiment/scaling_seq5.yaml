# @package _global_
# Mission-length scaling, k = 5 regions in order (experiments/scaling/README.md).
defaults:
  - override /system: quadrotor
  - override /controllers: scaling_seq
  - override /spec: scaling_seq5
  - override /reach: lp
  - override /dfa: progression

name: scaling_seq5
horizon_cap: 60
plots:
  enabled: false
