# The paper's simulation study ("Simulation Results and Performance Evaluation"),
# as a ROS 2 params file. Every number the paper gives is here; values it leaves
# open are marked OPEN with the choice and the reason.
#
#   quad-gpebo experiment                      # offline, all three schemes
#   ros2 run quad_gpebo_control observer_node --ros-args --params-file config/paper.yaml
#
# Sections are node names with wildcards, so they match in any namespace
# (default /quad). `/**` is shared by all three nodes.

/**:
  ros__parameters:
    model:                      # nominal model (paper values); the plant uses it as the truth
      mass: 2.0                 # m [kg]
      gravity: 9.8              # g [m/s^2]
      inertia: [1.25, 1.25, 2.5]  # I_x, I_y, I_z [kg m^2]
      arm_length: 0.35          # l [m]
      k_t: 0.035                # translational drag [N/(m/s)]
      k_c: 0.011                # rotational drag [N m/(rad/s)]
      c_t: 1.105e-5             # C_T thrust coefficient
      c_m: 1.779e-7             # C_m moment coefficient
    # OPEN: the paper gives no rate. 1 kHz is a common inner-loop rate and the
    # slowest that keeps the GPEBO's 0.5 ms filter (b_2 = 2000) resolvable.
    control_rate: 1000.0        # [Hz]
    actuator:
      # The paper's torques need negative squared speeds (see control/allocation.py):
      # 'signed' (reversible rotors) reproduces it; 'limited' is what real rotors do, and
      # the default where a file does not declare 'signed' (fail safe).
      mode: signed
      rotor_speed_max: 1000.0   # [rad/s], used in 'limited' mode (thrust/weight 2.25)

/**/plant:
  ros__parameters:
    duration: 50.0              # [s] (the paper's plots and disturbance end at 50 s)
    integration_substeps: 1     # RK4 steps per control period (halving changes ISE < 1 %, see tests)
    # OPEN: the paper gives no initial state. At rest at the origin (on the ground),
    # 1 m from x_d(0) = 1 and 2 m below z_d(0) = 2.
    initial_state: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # timing (lockstep | realtime) is node-local, default lockstep: not set here (a node's
    # `-p timing:=realtime` wins over any params file anyway: ros/parameters.py applies -p last).
    # Offline runner only (the nodes are always 'sampled'): 'continuous' is the
    # paper-style reference (controller, command filter, observer at every RK4 stage).
    loop: sampled
    disturbance:                # times absolute, as in the paper
      force:                    # F_dx = F_dy = F_dz [m/s^2]
        starts: [0.0, 10.0, 20.0, 30.0, 40.0]
        pieces: ["constant 0", "constant 3", "ramp 3 -0.2", "sine 3 3 1", "constant 0"]
        gain: [1.0, 1.0, 1.0]
      torque:                   # tau_dphi = tau_dtheta = tau_dpsi [rad/s^2]
        starts: [0.0, 10.0, 20.0, 30.0, 40.0]
        pieces: ["constant 0", "constant 2", "sine 2 2 1", "constant -2", "constant 0"]
        gain: [1.0, 1.0, 1.0]
    watchdog:
      timeout: 0.1              # [s] real-time mode: no fresh command for this long ...
      action: hover             # ... -> hover thrust, zero torque (docs/timing-and-bags.md)

/**/observer:
  ros__parameters:
    kind: gpebo                 # gpebo | eso | none
    gpebo:                      # per channel x, y, z, phi, theta, psi
      lambda: 500.0             # lambda_i (paper)
      # OPEN (paper: 0.4 to 0.48): the middle of the range, all channels.
      gamma: [0.44, 0.44, 0.44, 0.44, 0.44, 0.44]
      # OPEN (paper: rho in (0, 1)): the middle. Smaller rho converges sooner
      # (int Delta^2 >= -ln(1 - rho)/gamma) but amplifies xi = eta_hat/rho before.
      rho: 0.5
      # OPEN (paper: a_i1 70,000 to 300,000; b_i1 4.5 to 11): the geometric middle
      # of each range (the scale-neutral centre of ranges spanning x4.3 and x2.4),
      # all channels alike.
      a1: [144914.0, 144914.0, 144914.0, 144914.0, 144914.0, 144914.0]
      b1: [7.04, 7.04, 7.04, 7.04, 7.04, 7.04]
      a2: [250.0, 250.0, 250.0, 250.0, 250.0, 250.0]      # paper
      b2: [2000.0, 2000.0, 2000.0, 2000.0, 2000.0, 2000.0]  # paper
      substeps: 1               # DREM product substeps (filters are exact); 2 changes ISE < 0.1 %
      # Not in the paper: restart the dynamic extension every restart_period seconds,
      # with a smooth hand-over (0 = never, as the paper). Without restarts the position
      # channels stop adapting after ~6-7 min (Delta ~ e^{2At}, A = -k_t/m): see
      # observers/restarting.py and scripts/long_flight.py. 60 s suits long flights.
      restart_period: 0.0       # [s]
      handover: 1.0             # [s] blend from the old to the restarted instance
    eso:
      # OPEN (paper: no ESO gains). Scheme-neutral rule: the same bandwidth on the
      # measured pose as the GPEBO's measurement filter, w_o = lambda = 500 rad/s.
      # `quad-gpebo experiment --eso-sweep` reports how the result depends on it.
      bandwidth: [500.0, 500.0, 500.0, 500.0, 500.0, 500.0]

/**/controller:
  ros__parameters:
    trajectory:                 # x_d = cos 0.5t, y_d = sin 0.5t, z_d = 0.1t + 2, psi_d = pi/3 sin 0.5t
      kind: helix
      center: [0.0, 0.0, 2.0]
      radius: 1.0
      angular_rate: 0.5
      climb_rate: 0.1
      yaw_amplitude: 1.0471975511965976
      yaw_rate: 0.5
    position:                   # x, y, z (paper)
      alpha: [1.0, 1.0, 1.0]
      beta: [1.0, 1.0, 1.0]
      m: [7, 7, 7]
      n: [5, 5, 5]
      p: [15, 15, 15]
      q: [13, 13, 13]
      k1: [1.0, 1.0, 1.0]
      k2: [0.8, 0.8, 0.8]
    attitude:                   # phi, theta, psi (paper)
      alpha: [13.0, 13.0, 13.0]
      beta: [15.0, 15.0, 15.0]
      m: [9, 9, 9]
      n: [5, 5, 5]
      p: [5, 5, 5]
      q: [3, 3, 3]
      k1: [40.0, 40.0, 30.0]
      k2: [3.0, 3.0, 3.0]
    boundary_layer: 0.2         # d of sat(S, d) (paper)
    # OPEN: u_z + g is floored here (0.1 g) so the thrust never points down.
    thrust_floor: 0.98          # [m/s^2]
    # OPEN (paper silent on phi_d', phi_d''): a critically damped 2nd-order
    # filter, 100 rad/s: well above the position loop, 10x below the sample rate.
    command_filter:
      natural_frequency: 100.0  # [rad/s]
      damping: 1.0
      # OPEN (paper silent). 'attitude': the filter's integrators start at rest where
      # the vehicle is (measured roll/pitch, zero rate), as in the paper's block
      # diagram (vehicle at rest, level; docs/fidelity.md gives both starts'
      # numbers).
      # It feeds the filter's first acceleration w_n^2 (phi_c - phi)
      # forward: ~1,360 / 2,020 N m in the first ms (the vehicle starts 1 m / 2 m off
      # the path). The code default, for real vehicles, is 'command' (start at the
      # first command: ~40 N m, and a loop that does not amplify rounding).
      start: attitude
      # 'zoh': the exact samples of the filter driven by the held command (causal,
      # consistent value/rate/acceleration at t_k). 'implicit' (the command at t_k held
      # over the period before it) costs Y ISE x5.8 at 1 kHz: `quad-gpebo experiment
      # --discretisation`.
      scheme: zoh
    estimate_timeout: 0.05      # [s] stale estimates -> fallback (docs/timing-and-bags.md)
