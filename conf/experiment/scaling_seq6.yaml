# @package _global_
# Mission-length scaling, k = 6 regions in order (experiments/scaling/README.md).
defaults:
  - override /system: quadrotor
  - override /controllers: scaling_seq
  - override /spec: scaling_seq6
  - override /reach: lp
  - override /dfa: progression

name: scaling_seq6
horizon_cap: 60
plots:
  enabled: false
