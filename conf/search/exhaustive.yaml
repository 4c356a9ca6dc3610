# Exhaustive-horizon search: every controller of every edge, and dwelling in q before leaving it.
# Settings, types and defaults: plugins/search/settings.py (ExhaustiveSettings; the table in docs/configuration.md).
defaults:
  - /schema/search/exhaustive@_here_
  - _self_
