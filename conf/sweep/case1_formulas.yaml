# @package _global_
# UAV case I's X0 against a family of formulas over l1..l4 (reach, order, avoidance).
# Run: python -m nnltl -m +experiment=case1 +sweep=case1_formulas
# Table: <sweep dir>/summary.md; picture: <sweep dir>/verdict_map.png (verdict and time per formula).
cache:
  dir: ${paths.reach_cache_dir}   # reach sets shared on disk by the sweep's jobs (and later sweeps)
plots:
  enabled: false          # per-job plots would dominate the sweep's time
counterexample:
  samples: 200            # fewer simulated trajectories per failed edge than a single run (2000)
hydra:
  sweeper:
    params:
      spec.formula: >-
        'F l1',
        'F l2',
        'F l1 & F l2',
        '!(l3 | l4) U l1',
        '!(l3 | l4) U l2',
        'F (l1 & F l2)',
        'F (l2 & F l1)',
        'F l1 & F l2 & (!(l3 | l4) U l1) & (!(l3 | l4) U l2)'
