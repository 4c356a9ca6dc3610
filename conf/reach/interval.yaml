# Interval bound propagation: fast, sound, loose (step-wise boxes suffer the wrapping effect).
_target_: nnltl_plugins.reach.interval.IntervalReach
# Partitioning of X0 (docs/reach_backends.md, "Partitioning"): the keys and defaults of reach=lp, but X0 whole
partition: none           # none | uniform | adaptive
budget: 16
cells: null
split_dims: null
tolerance: 0.05
refine_dims: null
guide_samples: 500
seed: 0                   # adaptive: seed of the guide samples (reach=lp: the run's seed; here fixed, so that this file loads on its own)
refine_factor: 4
refine_max_budget: 256
round_off_abs: 1.0e-9   # outward padding of every box, covering float round-off
round_off_rel: 1.0e-9
