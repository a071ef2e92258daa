# No people: the bare room and cell, e.g. for learning the scanner's per-beam
# background model (shared/TASK.md section 4, people tracker step 1) or for
# runs that should not see anybody.
duration: 10.0
persons: []
