# Reachability benchmark app: python -m nnltl.reach.bench benchmark=NAME reach=NAME [reach.SETTING=VALUE ...]
defaults:
  - benchmark: double_integrator
  - reach: lp
  - _self_

runs: 5           # timed repetitions of the reach computation (the median is reported)
samples: 10000    # simulated initial states (boundary points included) for soundness and sampled widths
seed: 0           # seed of those samples
memory: true      # also measure the peak traced memory of one more (untimed) reach pass (peak_mib)
progress_every: 30  # seconds between progress lines on stderr during a timed run (run, step, elapsed)
blas_threads: 1   # threads of numpy's BLAS while the bench runs, as in a run (conf/config.yaml): one, for the same small matrices; null: the BLAS library's default (one per core)

hydra:
  run:
    dir: outputs/bench/${benchmark.name}/${hydra:runtime.choices.reach}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/bench_sweeps/${benchmark.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
