# @package _global_
# Mission-length scaling, k = 7 regions in order (experiments/scaling/README.md).
defaults:
  - override /system: quadrotor
  - override /controllers: scaling_seq
  - override /spec: scaling_seq7
  - override /reach: lp
  - override /dfa: progression

name: scaling_seq7
horizon_cap: 60
plots:
  enabled: false
