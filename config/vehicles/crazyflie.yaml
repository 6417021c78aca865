# Bitcraze Crazyflie 2.0 (30 g), RotorPy's published parameters:
#   rotorpy/vehicles/crazyflie_params.py ("RotorPy's file"; github.com/spencerfolk/rotorpy, read at commit
#   2499cabe2a7fa5aeebd6a9aa5523c9d85770379e) and the simulator rotorpy/vehicles/multirotor.py (0375b1e5).
#
#   quad-gpebo experiment --vehicle crazyflie
#
# A ROS 2 params file layered over a scenario (config/paper.yaml), see hummingbird.yaml and docs/vehicles.md.
# Numbers no code uses yet are marked NOT USED.

/**:
  ros__parameters:
    model:
      mass: 0.03                # 'mass' [kg]
      gravity: 9.81             # RotorPy's simulator (multirotor.py: g = 9.81) [m/s^2]
      inertia: [1.43e-5, 1.43e-5, 2.89e-5]  # 'Ixx', 'Iyy', 'Izz' [kg m^2]
      arm_length: 0.043         # 'd' [m]
      # Rotor drag 'k_d' 10.2506e-7 kg/rad linearised at hover, 4 k_d w_h, w_h = sqrt(m g / (4 C_T))
      # = 1788.6 rad/s: 0.007333 N/(m/s), A = -0.244 1/s (x, y; one drag for all axes in our model).
      # Not in our model (RotorPy's own: plant.rotorpy below): z: 4 'k_z' w_h = 0.005404 N/(m/s) ('k_z'
      # 7.553e-7); parasitic drag 'c_D*' 0 there.
      k_t: 0.007333             # [N/(m/s)]
      k_c: 0.0                  # no rotational damping in RotorPy ('k_flap' 0) [N m/(rad/s)]
      c_t: 2.3e-8               # 'k_eta' [N/(rad/s)^2]
      c_m: 7.8e-10              # 'k_m' [N m/(rad/s)^2]
      motor_time_constant: 0.072  # 'tau_m' [s]
    actuator:
      mode: limited             # one-directional rotors (RotorPy clips speeds at rotor_speed_min)
      rotor_speed_min: 0.0      # 'rotor_speed_min' [rad/s]
      rotor_speed_max: 2500.0   # 'rotor_speed_max' [rad/s] (thrust/weight 1.95)
    rotors:
      # RotorPy's numbering and spin directions, as hummingbird.yaml: r1..r4 = the paper's 2, 4, 1, 3.
      order: [2, 4, 1, 3]

/**/plant:
  ros__parameters:
    rotorpy:                    # RotorPy's own coefficients, for plant.backend: rotorpy (docs/rotorpy.md)
      c_d: [0.0, 0.0, 0.0]      # 'c_Dx', 'c_Dy', 'c_Dz' [N/(m/s)^2]
      k_d: 10.2506e-7           # 'k_d' rotor drag [kg/rad]
      k_z: 7.553e-7             # 'k_z' induced inflow [kg/rad]
      k_h: 0.0                  # 'k_h' [kg/m]
      k_flap: 0.0               # 'k_flap' [kg m/rad]
    disturbance:
      # The paper's schedule scaled to this vehicle's authority (params/vehicles.py disturbance_gains):
      # collective headroom at hover 9.36 m/s^2 -> force gain 0.49 * 9.36 / 6 = 0.7607; torque headroom
      # 597 / 597 / 329 rad/s^2 -> 1.
      force:
        gain: [0.7607, 0.7607, 0.7607]
      torque:
        gain: [1.0, 1.0, 1.0]

/**/observer:
  ros__parameters:
    gpebo:
      restart_period: auto      # 1.05 / 0.244 = 4.30 s (params/vehicles.py)

/**/controller:
  ros__parameters:
    smoothing:
      # the shaping term regularised (docs/smoothness.md): with the paper's law the rotor steps alternate
      # on 14 % (ARGPEBO) and 5 % (ESO) of steps after 2 s here (120 s, our plant, motor lag on); with it
      # 0.3-0.4 % for every scheme, and on RotorPy's Crazyflie every scheme flies (10 s: 0.2 % flips).
      # (Before the observers were fed the motor model, ESO diverged with it at 5.41 s on RotorPy.)
      kind: regularised
    command_filter:
      start: command
