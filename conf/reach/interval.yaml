# Interval bound propagation: fast, sound, loose (step-wise boxes suffer the wrapping effect).
_target_: nnltl_plugins.reach.interval.IntervalReach
defaults:
  - /partition/default@_here_
  - _self_
partition: none           # X0 in one piece; uniform | adaptive and the other keys of conf/partition/default.yaml as for reach=lp
round_off_abs: 1.0e-9   # outward padding of every box, covering float round-off
round_off_rel: 1.0e-9
