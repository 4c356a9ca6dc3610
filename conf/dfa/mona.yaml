# ltlf2dfa's LTLf grammar and encoding, translated by MONA on a private temporary file.
# Settings, types and defaults: plugins/dfa/settings.py (MonaSettings; the table in docs/dfa_builders.md).
defaults:
  - /schema/dfa/mona@_here_
  - _self_
