# Time-triggered composition (the default pipeline): one controller per DFA edge for a fixed horizon,
# found by the `search` stage over the unfolded DFA.
_target_: nnltl.compose.composition.TimeTriggered
