# Event-triggered composition: a mode map DFA state -> controller, verified by a tube of DFA-tagged reach sets
# (nnltl.compose.tube), deployed by nnltl.compose.supervisor.Supervisor (bundle: python -m nnltl.deploy.export RUN_DIR OUT).
_target_: nnltl_plugins.composition.event.EventTriggered
horizon_cap: ${horizon_cap}   # every trajectory must reach a good prefix of the task within this many steps in all
max_pieces: 8                 # above this many tube pieces in a step, the pieces of each DFA state are merged
max_union_pieces: 256         # a merged zonotope union with more pieces is box-reduced (groups -> bounding boxes)
max_reach_calls: 2000         # stop the search after this many one-step reach computations (undecided)
