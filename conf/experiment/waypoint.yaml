# @package _global_
# Pass a waypoint smaller than the spread of the arrival steps, then reach l2 (conf/spec/waypoint.yaml),
# on the planar velocity-controlled point. Time-triggered: no controller targets w (a warning), so its
# edge is tried with every configured controller, but no common step has every trajectory inside w (no
# common switching time; xi1 never gets there). Event-triggered (composition=event): the DFA moves on when each trajectory passes w.
defaults:
  - override /system: integrator2d
  - override /controllers: paper_example
  - override /spec: waypoint

name: waypoint
horizon_cap: 20
