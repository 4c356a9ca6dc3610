# LTLf -> minimal DFA by formula progression in pure Python (no MONA), over the labelling's alphabet.
# Settings, types and defaults: plugins/dfa/settings.py (ProgressionSettings; the table in docs/dfa_builders.md).
defaults:
  - /schema/dfa/progression@_here_
  - _self_
