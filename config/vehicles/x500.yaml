# Holybro X500 (2.06 kg) as PX4 simulates it in Gazebo: the x500 model of PX4's gz models,
#   github.com/PX4/PX4-gazebo-models models/x500_base/model.sdf (links, inertia, rotor poses; read at
#   commit 008216ec29bd87a0226576f72d5c96c0bdf53ca8) and models/x500/model.sdf (the four
#   MulticopterMotorModel plugins; commit 0f0e45da735515fdecc36442a7b57e7a68a1e686), "the SDF" below.
#
#   quad-gpebo experiment --vehicle x500
#
# A ROS 2 params file layered over a scenario (config/paper.yaml), see hummingbird.yaml and docs/vehicles.md.
# Numbers no code uses yet are marked NOT USED.

/**:
  ros__parameters:
    model:
      mass: 2.0643              # base_link 2.0 + 4 rotor links 0.016077 [kg]
      gravity: 9.8              # Gazebo's default world gravity [m/s^2]
      # base_link ixx, iyy, izz [kg m^2] (the rotor links' own inertia, < 3e-5, and their offset, left out)
      inertia: [0.021667, 0.021667, 0.04]
      arm_length: 0.24607       # rotor links at (+-0.174, +-0.174): 0.174 sqrt2 [m]
      # 'rotorDragCoefficient' 8.06428e-5 (force w v per rotor, in the rotor plane) linearised at hover,
      # 4 c w_h, w_h = sqrt(m g / (4 C_T)) = 769.1 rad/s: 0.2481 N/(m/s), A = -0.120 1/s.
      # NOT USED: 'rollingMomentCoefficient' 1e-6 (no such moment in our model); no z drag in the SDF.
      k_t: 0.2481               # [N/(m/s)]
      k_c: 0.0                  # no rotational damping in the SDF (<velocity_decay/> empty) [N m/(rad/s)]
      c_t: 8.54858e-6           # 'motorConstant' [N/(rad/s)^2]
      c_m: 1.36777e-7           # 'momentConstant' 0.016 m x motorConstant [N m/(rad/s)^2]
      # 'timeConstantUp' 0.0125 s, 'timeConstantDown' 0.025 s: our motor model has one time constant, the
      # mean of the two [s]
      motor_time_constant: 0.01875
    actuator:
      mode: limited             # one-directional rotors (the SDF clamps at maxRotVelocity)
      rotor_speed_min: 0.0      # the SDF sets no minimum (PX4's idle speed is a PX4 parameter) [rad/s]
      rotor_speed_max: 1000.0   # 'maxRotVelocity' [rad/s] (thrust/weight 1.69)
    rotors:
      # The SDF's rotor_0..rotor_3 (= PX4's motors 1..4) at (+,-), (-,+), (+,+), (-,-): front-right,
      # back-left, front-left, back-right, 'turningDirection' ccw, ccw, cw, cw: the paper's rotors 4, 3, 2, 1
      # with the paper's spin directions. The topic's rotor_1..rotor_4 are PX4's motors 1..4.
      order: [4, 3, 2, 1]

/**/plant:
  ros__parameters:
    disturbance:
      # The paper's schedule scaled to this vehicle's authority (params/vehicles.py disturbance_gains):
      # collective headroom at hover 6.76 m/s^2 -> force gain 0.49 * 6.76 / 6 = 0.5500; torque headroom
      # 112 / 112 / 5.59 rad/s^2 -> roll, pitch 1, yaw 0.49 * 5.59 / 4 = 0.6812.
      force:
        gain: [0.55, 0.55, 0.55]
      torque:
        gain: [1.0, 1.0, 0.6812]

/**/observer:
  ros__parameters:
    gpebo:
      restart_period: auto      # 1.05 / 0.120 = 8.74 s (params/vehicles.py)

/**/controller:
  ros__parameters:
    smoothing:
      # the shaping term's e'^(2-p/q) regularised inside 100 resolution widths (docs/smoothness.md):
      # on RotorPy it removes CNFTSM+ESO's rotor oscillation (27 -> 0.004 rad/s per step) and
      # lowers every scheme's RMSE
      kind: regularised
    command_filter:
      start: command
