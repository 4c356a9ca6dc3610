# @package _global_
# Mission-length scaling, k = 1 regions in order (experiments/scaling/README.md).
defaults:
  - override /system: quadrotor
  - override /controllers: scaling_seq
  - override /spec: scaling_seq1
  - override /reach: lp
  - override /dfa: progression

name: scaling_seq1
horizon_cap: 60
plots:
  enabled: false
