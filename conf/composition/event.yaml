# Event-triggered composition: a mode map DFA state -> controller, verified by a tube of DFA-tagged reach sets
# (nnltl.compose.tube), deployed by nnltl.compose.supervisor.Supervisor (bundle: python -m nnltl.deploy.export RUN_DIR OUT).
# Settings, types and defaults: plugins/composition/settings.py (EventSettings; the table in docs/configuration.md).
defaults:
  - /schema/composition/event@_here_
  - _self_
