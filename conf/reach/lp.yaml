# CROWN / Reach-LP relaxation with zonotopes carried across steps and initial-set partitioning.
_target_: nnltl_plugins.reach.lp.LPReach
partition: uniform        # none | uniform (a grid within the budget) | adaptive (bisect the loosest pieces, guided by simulation)
budget: 16                # most pieces of the initial set
cells: null               # uniform: X0's grid as cells per state dim instead of the budget's choice (e.g. [10,10,10,2,2,2]: per dim, X0's longest generator in it is cut into that many slabs; at most their product in pieces; an edge starting from an earlier edge's set is still cut within the budget; no refinement retries)
split_dims: null          # state dims along which X0 may be cut (null: any; only generators the network is sensitive to are cut)
tolerance: 0.05           # adaptive: stop when no piece sticks out beyond the simulated states by more than this fraction of their width
refine_dims: null         # adaptive: dims on which that excess is measured (null: all)
guide_samples: 500        # adaptive: simulated initial states
seed: ${seed}             # adaptive: seed of those samples (the run's seed)
intermediate: adaptive    # hidden-layer pre-activation bounds: adaptive (CROWN) | best (also intersected with the parallel/0/1-slope relaxations of the earlier layers: tighter, ~3x slower)
lower_slope: parallel     # ReLU lower relaxation: parallel (same slope as the upper chord: no gap growth) | adaptive (CROWN's 0/1)
max_generators: 50        # zonotope order budget per piece (including the n round-off columns); the rest is boxed (Girard)
output: zonotope          # zonotope (a union of zonotopes with several pieces; for a polytope X0 the template polytope) | box (their bounding box) | polytope (template)
polytope_template: octagon  # output=polytope: facet directions box (+-e_i) or octagon (also +-e_i +- e_j)
ellipsoid_generators: null  # most generators of an ellipsoidal X0's enclosing zonotope (null: 2n)
refine_factor: 4          # a failed edge that simulation shows is only loose is retried with this many times the budget ...
refine_max_budget: 256    # ... up to this many pieces (then the failure stands)
round_off_abs: 1.0e-9     # outward padding per step, covering float round-off
round_off_rel: 1.0e-9
alpha_steps: 0            # alpha-CROWN: projected Adam steps on the ReLU lower slopes per piece and step (0: off, plain CROWN); every iterate is sound, the best is kept
alpha_lr: 0.2             # alpha-CROWN: Adam step size on the slopes (in [0, 1])
alpha_layers: clip        # alpha-CROWN: whose bounds are optimised: output (the clipped output) | clip (also the raw output and the clip layers) | all (also every hidden layer: tighter, ~steps x slower)
alpha_objective: width    # alpha-CROWN: the output slopes minimise width (the next state's box, each dim / its current width) | gap (the relaxation gap's part of it) | concrete (the output bounds)
time_splits: 0            # branching in time: per step, bound the controller on the 2^k halves of each piece cut along its k generators of highest score (partition.scores) and merge them back into one affine bound (same piece count; ~2^k x slower)
time_budget: 0            # branching in time: before each step, bisect the pieces whose next sets are widest along their generator of highest score and keep both halves, up to this many pieces in all (0: off; partition none or uniform)
unroll_steps: 0           # 0: one step at a time (the relaxation gap carried as new generators) | W >= 1: each step's set bounded by CROWN through the last W steps of the closed loop, back to the set W steps earlier (tighter for steep controllers; W at least the horizon is the tight choice; with W = 30 over 30 steps 1.3-36x the work of one step at a time; partition none or uniform, no time splits or time budget; best with lower_slope adaptive)
chunk: 64                 # unroll_steps: pieces bounded together in one batch (the same sets whatever the value; measured: 6,144 pieces of 4x128, 2 steps, 22 s at 64 and 26 s at 256, one batch 825 s for 4 steps; 224 pieces of 3x64, 30 steps, 13.4-13.8 s at 64 and 12.3-12.6 s in one batch)
