# No tracking: results go only to the run dir (result.json, plots).
_target_: nnltl.track.tracker.NoOpTracker
