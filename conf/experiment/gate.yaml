# @package _global_
# Fly through a gate no controller targets, then reach l2 (conf/spec/gate.yaml), on the 6-D quadrotor.
# Time-triggered: no controller targets the gate (a warning), so its edge is tried with every configured
# controller, but no common step has every trajectory inside the thin gate (no common switching time). Event-triggered
# (composition=event): xi1 flies through the gate, the DFA moves on, xi2 flies to l2 (mode map 1: xi1, 2: xi2).
defaults:
  - override /system: quadrotor
  - override /controllers: uav
  - override /spec: gate
  - override /reach: lp

name: gate
horizon_cap: 60
