# @package _global_
# UAV case I over a 4 x 4 grid of X0 centres (px, py); pz, the velocities and the shape of X0 stay
# those of conf/spec/case1.yaml. Run: python -m nnltl -m +experiment=case1 +sweep=case1_grid
# Picture: <sweep dir>/verdict_map.png (verdict over px, py); table: <sweep dir>/summary.md.
x0_center:                # the swept centre coordinates (the sweeper sets px, py per job)
  px: 3.5
  py: 3.5
  pz: 2.9
spec:
  initial_set:
    center: ['${x0_center.px}', '${x0_center.py}', '${x0_center.pz}', 0.0, 0.0, 0.0]   # [px, py, pz, vx, vy, vz]
cache:
  dir: ${paths.reach_cache_dir}   # reach sets shared on disk by the sweep's jobs (and later sweeps)
plots:
  enabled: false          # per-job plots would dominate the sweep's time
counterexample:
  samples: 200            # fewer simulated trajectories per failed edge than a single run (2000)
hydra:
  sweeper:
    params:
      x0_center.px: 0.5,1.5,2.5,3.5
      x0_center.py: 0.5,1.5,2.5,3.5
