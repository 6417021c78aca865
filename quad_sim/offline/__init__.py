"""Offline runs of the closed loop with the simulated plant: one run or a batch, the stepped and continuous
loops, the paper's experiment, its metrics and figures."""
