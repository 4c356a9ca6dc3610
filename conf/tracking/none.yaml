# No tracking: results go only to the run dir (result.json, plots).
# Settings, types and defaults: nnltl/track/settings.py (NoOpSettings; the table in docs/tracking.md).
defaults:
  - /schema/tracking/none@_here_
  - _self_
