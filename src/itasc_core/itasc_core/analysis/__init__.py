"""Evaluation of recorded runs against the simulated cell's ground truth."""
