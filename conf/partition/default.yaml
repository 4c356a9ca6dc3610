# Partitioning of the initial set X0 (nnltl/reach/partitioner.py), the same keys for every reach backend: X0 is cut
# into pieces, the backend runs on each and the set is their union. reach=lp takes these defaults; reach=interval and
# reach=sdp set partition: none (their unpartitioned sets) and take the rest when it is set.
partition: uniform        # none | uniform (a grid within the budget) | adaptive (bisect the loosest pieces, guided by simulation)
budget: 16                # most pieces of the initial set
cells: null               # uniform: X0's grid as cells per state dim instead of the budget's choice (e.g. [10,10,10,2,2,2]: per dim, X0's longest generator in it is cut into that many slabs; at most their product in pieces; an edge starting from an earlier edge's set is still cut within the budget; no refinement retries)
split_dims: null          # state dims along which X0 may be cut (null: any; only generators the network is sensitive to are cut)
tolerance: 0.05           # adaptive: stop when no piece sticks out beyond the simulated states by more than this fraction of their width
refine_dims: null         # adaptive: dims on which that excess is measured (null: all)
guide_samples: 500        # adaptive: simulated initial states
seed: ${seed}             # adaptive: seed of those samples (the run's seed)
refine_factor: 4          # a failed edge that simulation shows is only loose is retried with this many times the budget ...
refine_max_budget: 256    # ... up to this many pieces (then the failure stands)
