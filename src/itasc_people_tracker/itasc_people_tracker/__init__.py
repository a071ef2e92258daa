"""People tracker on a 2D laser scanner.

Probabilistic background subtraction, variational Bayesian clustering, JPDAF and
sample-based JPDAF, discrete person-count estimator (docs/reference_task.md, the external estimators).
"""
