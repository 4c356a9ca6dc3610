# MLflow tracking: params (the flattened resolved config), metrics (verdict, DFA size, reach calls,
# seconds per stage), tags (experiment, backends, git commit), artifacts (result.json, plots, dfa.json).
_target_: nnltl_plugins.tracking.mlflow_tracker.MLflowTracker
uri: sqlite:///${paths.mlflow_db}   # the embedded SQLite store (default <working dir>/outputs/mlflow.db, see conf/paths/); or a server, e.g. http://host:5000
experiment: ${name}       # MLflow experiment the runs go to
artifact_location: null   # null: beside the SQLite file (<db dir>/mlartifacts); with a server, the server's default
parent_run_id: ${oc.env:NNLTL_PARENT_RUN_ID,null}   # set for every sweep job by the sweep callback (nests the run)
http_timeout: 10          # seconds per request to a tracking server
http_retries: 0           # retries of a failed request (a dead server is reported at once, not after minutes)
worker: true              # single runs: track in another process beside the run (mlflow's import, the store, the run opened off its critical path)
service_idle_s: ${oc.decode:${oc.env:NNLTL_TRACKING_SERVICE_IDLE_S,900}}   # worker: that process is a tracking service shared by later runs (mlflow imported and the store opened once), ending after this many idle seconds (default 900, or the environment's NNLTL_TRACKING_SERVICE_IDLE_S); 0: a forked tracker per run
service_dir: null         # the service's socket, lock and log (mode 0700); null: $XDG_RUNTIME_DIR/nnltl, else <tmp>/nnltl-<uid>
