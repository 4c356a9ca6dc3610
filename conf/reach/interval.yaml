# Interval bound propagation: fast, sound, loose (step-wise boxes suffer the wrapping effect).
# Settings, types and defaults: plugins/reach/settings.py (IntervalSettings; the table in docs/reach_backends.md).
defaults:
  - /schema/reach/interval@_here_
  - _self_
