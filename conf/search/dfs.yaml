# The paper's Reach_DFS (Alg. 2): depth-first over the unfolded DFA D', next state chosen at random.
# Settings, types and defaults: plugins/search/settings.py (DFSSettings; the table in docs/configuration.md).
defaults:
  - /schema/search/dfs@_here_
  - _self_
