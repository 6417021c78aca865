"""The kernels' array layouts: offsets into the per-run state row, the work vector and the configuration
vectors (:mod:`.program` fills them from the readable classes, :mod:`.core` and the stage kernels read them).

Every block is a run of named offsets into one float64 vector; a size constant ends each.
"""

from __future__ import annotations

from ..observers import OBSERVER_CODES

__all__ = [
    'B_MASS', 'B_G', 'B_IX', 'B_IY', 'B_IZ', 'B_L', 'B_KT', 'B_KC', 'B_CT', 'B_CM', 'B_DRAG', 'B_COUP', 'B_TAU',
    'B_SIZE', 'ST_ROTORS', 'ST_MODELLED', 'ST_HAS_MODELLED',
    'GPEBO', 'ESO', 'ST_X', 'ST_STARTED', 'ST_YPREV', 'ST_OMEGA', 'ST_FILT_ON', 'ST_FILT', 'ST_HAS_LAST',
    'ST_LAST_T', 'ST_LAST_Y', 'ST_PSI_PREV', 'ST_HAS_PSI', 'ST_CPSI_PREV', 'ST_HAS_CPSI', 'ST_CPREV', 'ST_TRIG',
    'ST_OBS', 'R_K', 'R_SERVING', 'R_FRESH', 'R_READY', 'R_NEXT', 'R_RESTARTS', 'R_WEIGHT', 'R_SLOTS', 'G_S', 'G_R',
    'G_PR', 'G_ETA', 'G_NU', 'G_Y', 'G_LAST', 'G_REG', 'REG_SIZE', 'G_SIZE', 'STATE_SIZE', 'P_X', 'P_K1', 'P_K2',
    'P_K3', 'P_K4', 'P_TMP', 'W_V', 'W_Z', 'W_OLD_ETA', 'W_TR', 'W_NEW', 'W_RESET', 'W_REF', 'W_X2', 'W_ETA',
    'W_UPOS', 'W_ATT', 'W_SIZE', 'O_KIND', 'O_PERIOD', 'O_LAM', 'O_H', 'O_SUBSTEPS', 'O_RHO', 'O_RESTARTING',
    'O_RESTART_SAMPLES', 'O_HANDOVER_SAMPLES', 'O_RPHI', 'O_RC0', 'O_RC1', 'O_NREG', 'O_GAMMA', 'O_REG_OF',
    'O_SIZE', 'C_ALPHA', 'C_BETA', 'C_K1', 'C_K2', 'C_MN', 'C_QP', 'C_EMN', 'C_EMN1', 'C_EPQ', 'C_E2PQ', 'C_D',
    'C_FLOOR', 'C_LIMITED', 'C_WMAX2', 'C_FILT', 'C_SMOOTH', 'C_SWIDTH', 'C_PERIOD', 'C_WMIN2', 'C_SIZE', 'T_KIND',
    'T_R', 'T_W', 'T_CLIMB', 'T_YAWA', 'T_YAWW',
    'T_CENTER', 'T_STEP_TIME', 'T_STEP', 'T_SIZE', 'L_RATE', 'L_PERIOD', 'L_SUBSTEPS', 'L_PLANT_LIMITED', 'L_WMAX',
    'L_DELAYED', 'L_NOISY', 'L_QUANTISED', 'L_MONITOR', 'L_K_LATE', 'L_ATT_LIMIT', 'L_POS_LIMIT2', 'L_ROUNDTRIP',
    'L_ROTOR_SOURCE', 'ROTOR_SOURCE_CODES',
    'L_SIZE', 'REC_FIELDS', 'REC_SIZE', 'M_SQ', 'M_AB', 'M_SQ_LATE', 'M_PEAK', 'M_N_LATE', 'M_ALIVE', 'M_REASON',
    'M_T_DIVERGED', 'M_REF', 'M_SIZE']


# ---- body rows (one per model): the coefficients and what follows from them
B_MASS, B_G, B_IX, B_IY, B_IZ, B_L, B_KT, B_KC, B_CT, B_CM = range(10)
B_DRAG = 10  # 6: A_i per channel
B_COUP = 16  # 3: (I_y - I_z)/I_x, (I_z - I_x)/I_y, (I_x - I_y)/I_z
B_TAU = 19  # motor time constant tau_m [s] (0: instant rotors)
B_SIZE = 20

GPEBO, ESO = OBSERVER_CODES["gpebo"], OBSERVER_CODES["eso"]  # (the third, "none": the finite difference)
ROTOR_SOURCE_CODES = {"command": 0.0, "modelled": 1.0, "measured": 2.0}  # observer.rotor_speeds

# ---- per-run state row
ST_X = 0  # 12 plant state
ST_STARTED = 12  # observer stage has a previous pose
ST_YPREV = 13  # 6 previous pose (observer stage)
ST_OMEGA = 19  # 4 rotor speeds held since the previous pose
ST_FILT_ON = 23  # command filter started
ST_FILT = 24  # 4: phi_d, phi_d', theta_d, theta_d'
ST_HAS_LAST = 28  # controller has a previous pose (the fallback's backward difference)
ST_LAST_T = 29
ST_LAST_Y = 30  # 6
ST_PSI_PREV = 36  # last measured yaw of the observer (unwrap of the quaternion round trip)
ST_HAS_PSI = 37
ST_CPSI_PREV = 38  # last yaw the controller acted on (its own unwrap)
ST_HAS_CPSI = 39
ST_CPREV = 40  # 2: the commands phi_c, theta_c of the previous call (command filter)
ST_TRIG = 44  # 6: sin, cos of phi, theta, psi of the observer's last pose (reused by the next step's b0)
ST_OBS = 52  # observer state (below)
# restarting wrapper, at ST_OBS
R_K, R_SERVING, R_FRESH, R_READY, R_NEXT, R_RESTARTS, R_WEIGHT = range(7)
R_SLOTS = 8
# one GPEBO instance (slot), relative
G_S = 0  # 6 x 4: eps, omega, qf1, qf2
G_R = 24  # 6 x 2
G_PR = 36  # 6 x 2 last kappa_f^T q_f
G_ETA = 48  # 6 x 2
G_NU = 60  # 6
G_Y = 66  # 6
G_LAST = 72  # 12 last output (velocity 6, disturbance 6)
G_REG = 84  # up to 6 regressors x 15: z (8), delta (3), products (3), det
REG_SIZE = 15
G_SIZE = G_REG + 6 * REG_SIZE
# ESO at ST_OBS: z (6 x 3), y (6); finite difference at ST_OBS: y (6)
ST_ROTORS = ST_OBS + R_SLOTS + 2 * G_SIZE  # 4: the plant's rotor speeds (its motors' state)
ST_MODELLED = ST_ROTORS + 4  # 4: the observer's motor model of the commands (observer.rotor_speeds: modelled)
ST_HAS_MODELLED = ST_MODELLED + 4  # the motor model has started (from the observer's nominal hover)
STATE_SIZE = ST_HAS_MODELLED + 1

# ---- plant work rows (plant_step's ws, (>= 6, 12))
P_X, P_K1, P_K2, P_K3, P_K4, P_TMP = range(6)

# ---- observer and controller work vector (1-D, W_SIZE): scratch at fixed offsets, no array views
W_V = 0  # 8: input vector of a linear step
W_Z = 8  # 8: copy of a regressor's z
W_OLD_ETA = 16  # 12: eta_hat before the update (overflow guard)
W_TR = 28  # 6: sin, cos of phi, theta, psi of the current pose
W_NEW = 34  # 12: the fresh instance's estimate (restarting wrapper)
W_RESET = 46  # 12: output of a restarted instance's reset (discarded)
W_REF = 58  # 12: reference, rows position, velocity, acceleration, (yaw, yaw rate, yaw acceleration)
W_X2 = 70  # 6: velocity estimate used by the law
W_ETA = 76  # 6: disturbance estimate used by the law
W_UPOS = 82  # 3: required position-channel inputs
W_ATT = 85  # 6: command filter values, rates, accelerations of phi_d, theta_d (row-major 3 x 2)
W_SIZE = 91

# ---- observer configuration vector
O_KIND = 0  # observers.OBSERVER_CODES
O_PERIOD = 1
O_LAM = 2
O_H = 3  # GPEBO substep h = period / substeps
O_SUBSTEPS = 4
O_RHO = 5
O_RESTARTING = 6
O_RESTART_SAMPLES = 7
O_HANDOVER_SAMPLES = 8
O_RPHI, O_RC0, O_RC1 = 9, 10, 11  # scalar first-order-hold weights of r (lam, h)
O_NREG = 12
O_GAMMA = 13  # 6
O_REG_OF = 19  # 6: regressor index of each channel
O_SIZE = 25

# ---- controller configuration vector
C_ALPHA = 0  # 6: position x, y, z then attitude phi, theta, psi
C_BETA = 6
C_K1 = 12
C_K2 = 18
C_MN = 24  # m / (alpha n)
C_QP = 30  # beta q / p
C_EMN = 36  # m/n
C_EMN1 = 42  # (m - n)/n  (even power)
C_EPQ = 48  # p/q
C_E2PQ = 54  # (2q - p)/q
C_D = 60  # boundary layer
C_FLOOR = 61  # thrust floor
C_LIMITED = 62  # actuator mode: 0 signed, 1 limited
C_WMAX2 = 63  # rotor_speed_max ** 2
C_FILT = 64  # 11: command filter p00, p01, p10, p11, a0, a1, b0, b1, w_n^2, 2 zeta w_n, start (1: attitude)
C_SMOOTH = 75  # the shaping term's remedy: 0 paper, 1 regularised, 2 implicit (control/smoothing.py)
C_SWIDTH = 76  # 6: regularised widths per channel
C_PERIOD = 82  # control period h (implicit)
C_WMIN2 = 83  # rotor_speed_min ** 2 (limited allocation)
C_SIZE = 84

# ---- trajectory configuration vector
T_KIND = 0  # 0 helix, 1 hover, 2 step, 3 figure_eight
T_R, T_W, T_CLIMB, T_YAWA, T_YAWW = 1, 2, 3, 4, 5
T_CENTER = 6  # 3
T_STEP_TIME = 9
T_STEP = 10  # 3
T_SIZE = 13

# ---- loop options vector
L_RATE = 0  # control rate [Hz]; controller time t_k = k / rate
L_PERIOD = 1  # plant period 1/rate; plant time k * period
L_SUBSTEPS = 2  # RK4 steps per period
L_PLANT_LIMITED = 3
L_WMAX = 4
L_DELAYED, L_NOISY, L_QUANTISED = 5, 6, 7
L_MONITOR = 8  # accumulate metrics and check divergence
L_K_LATE = 9
L_ATT_LIMIT = 10
L_POS_LIMIT2 = 11
L_ROUNDTRIP = 12  # measured attitude through the quaternion round trip, as the nodes see it
L_ROTOR_SOURCE = 13  # the observer's rotor speeds: 0 command, 1 modelled, 2 measured (ROTOR_SOURCE_CODES)
L_SIZE = 14

REC_FIELDS = (("state", 12), ("disturbance", 6), ("velocity_hat", 6), ("disturbance_hat", 6), ("reference", 6),
              ("reference_rate", 6), ("u", 4), ("omega", 4), ("surface", 6))
REC_SIZE = 56

# ---- per-run metric row (Monte Carlo accumulators)
M_SQ, M_AB, M_SQ_LATE, M_PEAK = 0, 3, 6, 9
M_N_LATE = 12
M_ALIVE = 13
M_REASON = 14
M_T_DIVERGED = 15
M_REF = 16  # 3: p_d at the current step
M_SIZE = 19


