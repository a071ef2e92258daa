# No people: the bare room and cell, e.g. for learning the scanner's per-beam
# background model (docs/reference_task.md, the people tracker) or for
# runs that should not see anybody.
duration: 10.0
persons: []
