# The paper's vehicle ("Simulation Results and Performance Evaluation"): today's numbers, the same as
# config/paper.yaml, so that
#
#   quad-gpebo experiment --vehicle paper        # == quad-gpebo experiment (the paper tables)
#
# A vehicle file is a ROS 2 params file layered over a scenario (config/paper.yaml): a later file wins
# (docs/vehicles.md). Every key sits in the section config/paper.yaml has it in.
#
# Every number here is used.

/**:
  ros__parameters:
    model:                      # the paper's Table of parameters
      mass: 2.0                 # m [kg]
      gravity: 9.8              # g [m/s^2]
      inertia: [1.25, 1.25, 2.5]  # I_x, I_y, I_z [kg m^2]
      arm_length: 0.35          # l [m]
      k_t: 0.035                # translational drag, all three axes [N/(m/s)]
      k_c: 0.011                # rotational drag [N m/(rad/s)]
      c_t: 1.105e-5             # C_T [N/(rad/s)^2]
      c_m: 1.779e-7             # C_m [N m/(rad/s)^2]
      motor_time_constant: 0.0  # the paper's rotors are instant [s]
    actuator:
      # The paper's torques need negative squared speeds (control/allocation.py): reversible rotors,
      # declared here as the fail-safe default is 'limited'.
      mode: signed
      rotor_speed_min: 0.0      # [rad/s] ('limited' only; the paper gives no limits)
      rotor_speed_max: 1000.0   # [rad/s] ('limited' only: thrust/weight 2.25; OPEN in the paper)
    rotors:
      # Layout: the paper's X, rotors 1..4 back-right, front-left, back-left, front-right; 1, 2 spin
      # clockwise seen from above, 3, 4 counter-clockwise (U4 = C_m (w1^2 + w2^2 - w3^2 - w4^2) > 0 turns
      # the vehicle counter-clockwise). On the topic as numbered here.
      order: [1, 2, 3, 4]
