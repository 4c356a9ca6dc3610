# nnltl primary config. Pick an experiment with +experiment=NAME; every stage is a config group.
# A `_target_: nnltl_plugins.reach.lp.LPReach` in a group names the class LPReach in plugins/reach/lp.py
# (the folder plugins/ is installed under the import name nnltl_plugins).
defaults:
  - system: integrator2d
  - controllers: paper_example
  - spec: paper_example
  - dfa: mona
  - reach: lp
  - search: dfs
  - composition: auto
  - paths: default
  - tracking: mlflow
  - _self_

name: run            # experiment name (tags, run-dir name)
seed: 0              # seeds the search's random choices and the validation samples
horizon_cap: 50      # largest horizon H tried on one DFA edge before goal_not_reached
progress_s: 10       # a reach computation still running logs its step this often (seconds); every attempt logs its outcome
debug: false         # true: show full tracebacks instead of one-line errors
blas_threads: 1      # threads of numpy's BLAS in a run (and its figure process): its matrices are small, so more threads only spin and take the cores the figure and tracker processes need; null: the BLAS library's default
verify:
  rule: settle       # edge rule: settle (early entry into the goal allowed if it stays there; default) | strict (the paper's: R_t in the stay set until R_H is inside the goal)
  keep_sets: 200     # reach sets kept per attempt and per cached computation; a longer attempt keeps every 2nd, 4th, ... step and its last set (validation checks the kept ones)
  fixed_point:       # stop an attempt early when a box around its sets is invariant and reads no goal symbol (no later horizon can verify the edge)
    every: 20        # look for such a box every this many steps (0: never); each look costs one backend step
    margin: 0.1      # the box: hull of the sets since the last look, widened by this fraction of its width per side
    floor: 1.0e-3    # ... and by at least this much (state units) in every coordinate
validation:
  samples: 10000     # initial states simulated after every verified verdict (boundary points included)
cache:
  enabled: true      # identical reach computations (controller, initial set, backend settings) are done once per run
  dir: null          # a directory (e.g. ${paths.reach_cache_dir}): also keep reach sets on disk across runs and sweep jobs
counterexample:
  samples: 2000      # initial states simulated per failed edge: a real violation, no common switching time, or loose sets (then the backend is refined and the edge retried; event-triggered: per failed run of the tube, whether to continue it re-partitioned); 0: off
  first: 100         # initial states simulated per edge BEFORE its reach sets: one that breaks the edge rule proves no horizon can verify the edge, which then fails without reachability; 0: off
plots:
  enabled: true      # reach sets per attempted edge and the DFA, under <run dir>/plots
  max_edges: 30      # plot at most this many attempts
  trajectories: 30   # sampled trajectories drawn over the reach sets
  worker: true       # draw the figures in another process while validation runs: the tracking service when it is up, else a fork (false: after the run, in this process)
  colour_map: viridis  # matplotlib colour map of the reach sets R_t, coloured by their step t (the colour bar gives the numbers)
  panel_size: [4.6, 5.2]  # inches (width, height) of one projection panel of the edge and tube figures
  dpi: 110           # pixels per inch of the PNGs
  axis_names: [p_x, p_y, p_z, v_x, v_y, v_z]  # the figures' names of state dimensions 0, 1, ... (x<d> beyond the list)

hydra:
  callbacks:
    sweep:             # multirun: parent MLflow run, child run per job, summary table + verdict map in the sweep dir
      _target_: nnltl_plugins.tracking.sweep_callback.SweepCallback
      summary: summary            # <sweep dir>/summary.md and summary.csv
      map_file: verdict_map.png   # <sweep dir>/verdict_map.png
  run:
    dir: ${paths.runs_dir}/${name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${paths.sweeps_dir}/${name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  job_logging:
    handlers:
      file:            # the run's log file; one that cannot be written (a full disk) is one warning, not a traceback a line
        class: nnltl.run.app.RunLogFile
