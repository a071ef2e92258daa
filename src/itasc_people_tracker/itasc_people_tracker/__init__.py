"""People tracker on a 2D laser scanner: probabilistic background subtraction, variational Bayesian clustering, JPDAF and sample-based JPDAF, discrete person-count estimator."""
