# @package _global_
# Mission-length scaling, k = 4 regions in order (experiments/scaling/README.md).
defaults:
  - override /system: quadrotor
  - override /controllers: scaling_seq
  - override /spec: scaling_seq4
  - override /reach: lp
  - override /dfa: progression

name: scaling_seq4
horizon_cap: 60
plots:
  enabled: false
