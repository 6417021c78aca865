# AscTec Hummingbird (0.5 kg), RotorPy's published parameters:
#   rotorpy/vehicles/hummingbird_params.py ("RotorPy's file"; github.com/spencerfolk/rotorpy, read at commit
#   4d7fca10e451d43e92d6a037e3a8f3181d4ab1c0) and the simulator rotorpy/vehicles/multirotor.py (0375b1e5).
#
#   quad-gpebo experiment --vehicle hummingbird
#   quad-gpebo experiment --config config/paper.yaml config/vehicles/hummingbird.yaml      # the same
#   ... --ros-args --params-file config/paper.yaml --params-file config/vehicles/hummingbird.yaml
#
# A ROS 2 params file layered over a scenario (config/paper.yaml): a later file wins, every key sits in the
# section config/paper.yaml has it in (docs/vehicles.md). The scenario part (plant, observer, controller
# sections) is derived from the vehicle's numbers by the rules of quad_gpebo_control/params/vehicles.py.
# Numbers no code uses yet are marked NOT USED.

/**:
  ros__parameters:
    model:
      mass: 0.5                 # 'mass' [kg]
      gravity: 9.81             # RotorPy's simulator (multirotor.py: g = 9.81) [m/s^2]
      inertia: [3.65e-3, 3.68e-3, 7.03e-3]  # 'Ixx', 'Iyy', 'Izz' [kg m^2] (products of inertia 0 there too)
      arm_length: 0.17          # 'd': rotors at d (+-sqrt2/2, +-sqrt2/2, 0) [m]
      # Rotor drag ('k_d' 1.19e-4 kg/rad: H force -k_d w v per rotor, body x and y) linearised at hover,
      # 4 k_d w_h, w_h = sqrt(m g / (4 C_T)) = 469.2 rad/s: 0.2233 N/(m/s), A = -k_t/m = -0.447 1/s.
      # Our model has one linear drag for all three axes (world frame; equal to body x, y when level).
      # Not in our model (RotorPy's own: plant.rotorpy below): z: 4 'k_z' w_h = 0.4354 N/(m/s) (induced
      # inflow 'k_z' 2.32e-4); parasitic drag 'c_Dx', 'c_Dy' 0.5e-2, 'c_Dz' 1e-2 N/(m/s)^2 (quadratic).
      k_t: 0.2233               # [N/(m/s)]
      k_c: 0.0                  # RotorPy has no rotational damping ('k_flap' 0) [N m/(rad/s)]
      c_t: 5.57e-6              # 'k_eta' [N/(rad/s)^2]
      c_m: 1.36e-7              # 'k_m' [N m/(rad/s)^2]
      motor_time_constant: 0.005  # 'tau_m' [s] (RotorPy 3.0.0's 'motor_noise_std' is 0)
    actuator:
      mode: limited             # one-directional rotors
      rotor_speed_min: 0.0      # 'rotor_speed_min' [rad/s]
      rotor_speed_max: 1500.0   # 'rotor_speed_max' [rad/s] (thrust/weight 10.2)
    rotors:
      # RotorPy's r1..r4 at d(+,+), d(+,-), d(-,-), d(-,+) (front-left, front-right, back-right,
      # back-left), 'rotor_directions' [1, -1, 1, -1] (yaw moment +k_m w^2: clockwise seen from above):
      # the paper's rotors 2, 4, 1, 3 with the paper's spin directions. So the topic's rotor_1..rotor_4
      # are RotorPy's r1..r4 and a bridge maps rotor_i to RotorPy's rotor i.
      order: [2, 4, 1, 3]

/**/plant:
  ros__parameters:
    rotorpy:                    # RotorPy's own coefficients, for plant.backend: rotorpy (docs/rotorpy.md)
      c_d: [0.5e-2, 0.5e-2, 1.0e-2]  # 'c_Dx', 'c_Dy', 'c_Dz' parasitic drag [N/(m/s)^2]
      k_d: 1.19e-4              # 'k_d' rotor drag [kg/rad]
      k_z: 2.32e-4              # 'k_z' induced inflow [kg/rad]
      k_h: 3.39e-3              # 'k_h' translational lift [kg/m]
      k_flap: 0.0               # 'k_flap' flapping moment [kg m/rad]
    disturbance:
      # The paper's schedule scaled to this vehicle's authority (params/vehicles.py disturbance_gains:
      # min(1, 0.49 headroom / peak)): headroom at hover 90.5 m/s^2 collective, 162 / 160 / 17.0 rad/s^2
      # roll / pitch / yaw: the paper's schedule unscaled.
      force:
        gain: [1.0, 1.0, 1.0]
      torque:
        gain: [1.0, 1.0, 1.0]

/**/observer:
  ros__parameters:
    gpebo:
      restart_period: auto      # 1.05 / max|A_i| = 1.05 / 0.447 = 2.35 s (params/vehicles.py)
    eso:
      # 1/tau_m = 200 rad/s, the motors' bandwidth, instead of the paper scenario's 500: with the motor
      # lag and the saturation-aware allocation CNFTSM+ESO at 500 loses this vehicle at 41.7 s (after the
      # 40 s disturbance step, 3.2 % of steps saturated); 100 / 200 / 300 fly the 120 s (docs/vehicles.md)
      bandwidth: [200.0, 200.0, 200.0, 200.0, 200.0, 200.0]

/**/controller:
  ros__parameters:
    smoothing:
      # the shaping term's e'^(2-p/q) regularised inside 100 resolution widths (docs/smoothness.md):
      # on RotorPy (5 ms motors) it removes CNFTSM+ESO's rotor oscillation (7.7 -> 0.003 rad/s per
      # step) and lowers every scheme's RMSE
      kind: regularised
    command_filter:
      start: command            # 'attitude' pins rotors at their limits for the first ~40 ms
