# CROWN / Reach-LP relaxation with zonotopes carried across steps and initial-set partitioning.
# Settings, types and defaults: plugins/reach/settings.py (LPSettings; the table in docs/reach_backends.md).
defaults:
  - /schema/reach/lp@_here_
  - _self_
