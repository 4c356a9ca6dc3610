# Time-triggered composition (the default pipeline): one controller per DFA edge for a fixed horizon,
# found by the `search` stage over the unfolded DFA.
# Settings, types and defaults: nnltl/compose/settings.py (TimeSettings; the table in docs/configuration.md).
defaults:
  - /schema/composition/time@_here_
  - _self_
