# Time-triggered composition (the default pipeline): one controller per DFA edge for a fixed horizon,
# found by the `search` stage over the unfolded DFA (built only with this composition).
_target_: nnltl_plugins.composition.time.TimeTriggered
_recursive_: false    # the search stage is built by the composition, with its own one-line errors
search: ${search}     # the search strategy: search=dfs|bfs|exhaustive
rule: ${verify.rule}  # the edge rule: settle | strict
