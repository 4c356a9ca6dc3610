# Breadth-first over the unfolded DFA D': the strategy found has the fewest switches.
# Settings, types and defaults: plugins/search/settings.py (BFSSettings; the table in docs/configuration.md).
defaults:
  - /schema/search/bfs@_here_
  - _self_
