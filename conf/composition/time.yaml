# Time-triggered composition (the default pipeline): one controller per DFA edge for a fixed horizon,
# found by the `search` stage over the unfolded DFA (built only with this composition).
# Settings, types and defaults: plugins/composition/settings.py (TimeSettings; the table in docs/configuration.md
# says what each does). Its keys and defaults:
# settings: composition/time (written by python scripts/settings_tables.py)
#   search: ${search}
#   rule: ${verify.rule}
# end settings
defaults:
  - /schema/composition/time@_here_
  - _self_
