# MLflow tracking: params (the flattened resolved config), metrics (verdict, DFA size, reach calls,
# seconds per stage), tags (experiment, backends, git commit), artifacts (result.json, plots, dfa.json).
# Settings, types and defaults: plugins/tracking/settings.py (MLflowSettings; the table in docs/tracking.md).
defaults:
  - /schema/tracking/mlflow@_here_
  - _self_
