# Automatic composition (the default): the compositions in `order` (time, then event) until one verifies.
# Each keeps its own settings, under its name: composition.event.refinements=2, composition.time.rule=strict.
# Settings, types and defaults: plugins/composition/settings.py (AutoSettings; the table in docs/configuration.md).
defaults:
  - /schema/composition/auto@_here_
  - /composition/time@time
  - /composition/event@event
  - _self_
