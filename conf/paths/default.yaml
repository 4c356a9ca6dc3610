# Where a run's outputs go: every location below (and hydra.run.dir, hydra.sweep.dir, the MLflow store
# tracking.uri) is derived from output_dir. Move everything with paths.output_dir=DIR.
output_dir: ${nnltl.cwd:}/outputs        # outputs/ in the folder the run is started from (a sweep's jobs keep their launcher's)
runs_dir: ${paths.output_dir}/runs       # single runs: <runs_dir>/<name>/<time>
sweeps_dir: ${paths.output_dir}/sweeps   # sweeps: <sweeps_dir>/<name>/<time>/<job number>
mlflow_db: ${paths.output_dir}/mlflow.db # the SQLite store of tracking=mlflow (artifacts beside it, in mlartifacts/)
reach_cache_dir: ${paths.output_dir}/reach_cache  # reach sets kept on disk when cache.dir points here (the sweep configs do)
