# @package _global_
# Pass a waypoint smaller than the spread of the arrival steps, then reach l2 (conf/spec/waypoint.yaml),
# on the planar velocity-controlled point. Time-triggered: the w edge has no candidate controller (a
# warning); with spec.controller_of={w: xi2} it has one, but no common step has every trajectory inside
# w. Event-triggered (composition=event): the DFA moves on when each trajectory passes w.
defaults:
  - override /system: integrator2d
  - override /controllers: paper_example
  - override /spec: waypoint

name: waypoint
horizon_cap: 20
