"""iTASC core: task model, automatic derivation of A and B, prioritised solver, EKF on uncertainty coordinates; the solver node, the experiment launcher and the MCAP bag tools."""
