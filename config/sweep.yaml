# Monte Carlo robustness study of the paper scenario (plain YAML, not a ROS
# params file; read by `quad-gpebo sweep`). Every scheme runs every variant;
# run i's seed derives from `seed`, and everything random about the run
# (plant, initial state, disturbance, noise) follows from that seed:
#
#   quad-gpebo sweep config/sweep.yaml                    # the study
#   quad-gpebo sweep config/sweep.yaml --run-index 7      # run 7 alone (batch=None)
#   quad-gpebo sweep config/sweep.yaml --rerun SEED       # a run by its seed
#
# Continuous values: a number (fixed) or [low, high] (uniform per run).
# Discrete values: a value or a list of choices (uniform per run).

scenario: paper.yaml            # relative to this file
runs: 100
seed: 2024
duration: 20.0                  # [s] per run (omit: the scenario's 50 s)
schemes: [nftsm, eso, gpebo]
batch_size: 512                 # most runs stepped together in one process

uncertainty:                    # plant = nominal (1 + U(-x, x)); controller and observer keep nominal
  mass: 0.10
  inertia: 0.10                 # I_x, I_y, I_z independently
  k_t: 0.20
  k_c: 0.20
  c_t: 0.05
  c_m: 0.05

measurement:                    # what the observer and controller see
  position_noise: [0.0, 0.0002] # std [m]
  attitude_noise: [0.0, 0.0002] # std [rad]
  position_quantum: 0.0         # [m] (0: none)
  attitude_quantum: 0.0         # [rad]
  latency: [0, 1]               # [control steps]

control_rate: [1000.0]          # [Hz]; equal rates share batches
actuator: [signed]              # signed | limited (real rotors, w in [0, rotor_speed_max])

initial_offset:                 # added to plant.initial_state, U(-x, x) per component
  position: 0.2                 # [m]
  attitude: 0.05                # [rad]
  velocity: 0.0                 # [m/s]
  rate: 0.0                     # [rad/s]

disturbance:
  force_scale: [0.5, 1.5]       # factor on F_d
  torque_scale: [0.5, 1.5]      # factor on tau_d
  profiles: [scenario, gusts]   # one family per run; 'scenario' = the scenario's own (paper) profile
  families:
    gusts:                      # sinusoidal gusts from t = 2 s (same piece grammar as the scenario)
      force:
        starts: [0.0, 2.0]
        pieces: ["constant 0", "sine 0 2 3 0.5"]
      torque:
        starts: [0.0, 2.0]
        pieces: ["constant 0", "sine 0 1 2"]

divergence:                     # a run beyond these is frozen and counted as diverged
  attitude: 80.0                # [deg] |phi| or |theta|
  position_error: 10.0          # [m]

settle: 5.0                     # [s] RMSE and peak after this
