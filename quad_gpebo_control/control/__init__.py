"""The control side of the core: the CNFTSM law and what it leans on.

* :mod:`.cnftsm`: the paper's continuous nonsingular fast terminal sliding
  mode controller (position and attitude loops, desired attitude);
* :mod:`.command_filter`: the second-order filter giving the attitude loop
  its reference rates;
* :mod:`.allocation`: ``[U1, U2, U3, U4]`` -> rotor speeds (the inverse of
  :func:`quad_gpebo_control.model.mixer`);
* :mod:`.trajectories`: the reference trajectories.

No ROS import; the compiled copy is :mod:`quad_gpebo_control.kernels`.
"""
