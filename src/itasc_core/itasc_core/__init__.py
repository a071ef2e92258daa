"""iTASC core: the task model, automatic derivation of A and B, the prioritised solver, the EKF on
uncertainty coordinates; the solver node, the experiment launcher and the MCAP bag tools."""
