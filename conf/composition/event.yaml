# Event-triggered composition: a mode map DFA state -> controller, verified by a tube of DFA-tagged reach sets
# (nnltl.compose.tube), deployed by nnltl.compose.supervisor.Supervisor (bundle: python -m nnltl.deploy.export RUN_DIR OUT).
# Settings, types and defaults: plugins/composition/settings.py (EventSettings; the table in docs/configuration.md
# says what each does); set one with composition.KEY=VALUE. Its keys and defaults:
# settings: composition/event (written by python scripts/settings_tables.py)
#   horizon_cap: ${horizon_cap}
#   max_pieces: 8
#   max_union_pieces: 256
#   max_reach_calls: 2000
#   refinements: 2
# end settings
defaults:
  - /schema/composition/event@_here_
  - _self_
