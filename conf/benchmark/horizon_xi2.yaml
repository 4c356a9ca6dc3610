# Horizon scaling: one closed loop (the shipped 6-30-30-3 xi2 from case I's
# ellipsoid) over 300 steps; shorter horizons with benchmark.steps=N.
defaults:
  - size_xi2_2x30
  - _self_
name: horizon_xi2
steps: 300
