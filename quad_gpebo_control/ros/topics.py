"""The topic contract: every topic the nodes exchange, in one place.

Names are relative, so every node resolves them inside its namespace
(default ``/quad``) and they can be remapped with ``--ros-args -r``.
``/clock`` is absolute, as ROS requires.

Conventions (REP-103 / REP-105):
- ``world`` is an inertial ENU frame, z up (the paper's z axis, gravity -z);
  ``base_link`` is the body frame.
- Attitude is the paper's Z-Y-X Euler angles (psi yaw, theta pitch, phi roll),
  carried as a unit quaternion (x, y, z, w).
"""

from dataclasses import dataclass

WORLD_FRAME = "world"
BODY_FRAME = "base_link"
DEFAULT_NAMESPACE = "/quad"
ROTOR_NAMES = ("rotor_1", "rotor_2", "rotor_3", "rotor_4")


@dataclass(frozen=True)
class Topic:
    name: str  # relative name (resolved in the node's namespace) or absolute
    type: str  # ROS 2 interface name, 'pkg/msg/Type'
    publisher: str
    subscribers: tuple[str, ...]
    description: str


CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", "plant", ("observer", "controller"),
              "simulated time (lockstep mode)")
POSE = Topic("pose", "geometry_msgs/msg/PoseStamped", "plant", ("observer", "controller"),
             "measured position and attitude, world frame; no velocity")
ROTOR_SPEEDS = Topic("rotor_speeds", "sensor_msgs/msg/JointState", "controller", ("plant", "observer"),
                     "signed rotor speeds in rad/s (velocity field), names rotor_1..rotor_4")
ROTOR_SPEEDS_MEASURED = Topic("rotor_speeds/measured", "sensor_msgs/msg/JointState", "plant", ("observer",),
                              "the rotors' own speeds [rad/s] at the pose's stamp, numbered as rotor_speeds "
                              "(the motors' state; observer.rotor_speeds: measured)")
ESTIMATE_ODOMETRY = Topic("estimate/odometry", "nav_msgs/msg/Odometry", "observer", ("controller",),
                          "measured pose + estimated twist (body frame), stamped with the pose it used")
ESTIMATE_DISTURBANCE = Topic("estimate/disturbance", "geometry_msgs/msg/AccelStamped", "observer",
                             ("controller",),
                             "estimated lumped disturbances: linear m/s^2 (world), "
                             "angular rad/s^2 on the Euler-angle accelerations")
REFERENCE = Topic("reference", "trajectory_msgs/msg/MultiDOFJointTrajectory", "controller", (),
                  "the reference tracked at this step (position, attitude incl. phi_d, theta_d)")
GROUND_TRUTH_ODOMETRY = Topic("ground_truth/odometry", "nav_msgs/msg/Odometry", "plant", (),
                              "true state, for evaluation only")
GROUND_TRUTH_DISTURBANCE = Topic("ground_truth/disturbance", "geometry_msgs/msg/AccelStamped", "plant",
                                 (), "true lumped disturbances, for evaluation only")
WRENCH_DEMANDED = Topic("wrench/demanded", "geometry_msgs/msg/WrenchStamped", "controller", (),
                        "the law's demand: collective thrust U1 [N] as force z, torques U2..U4 [N m], frame "
                        "base_link (FLU); for a stack with its own mixer (controller wrench:=true)")
WRENCH_ACHIEVED = Topic("wrench/achieved", "geometry_msgs/msg/WrenchStamped", "controller", (),
                        "the wrench the published rotor speeds give (the model's mixer): the demand as the "
                        "rotor limits let it through (controller wrench:=true)")
DIAGNOSTICS = Topic("diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "every node", (),
                    "counters of rejected messages, missed deadlines, watchdog events")

ALL_TOPICS = (CLOCK, POSE, ROTOR_SPEEDS, ROTOR_SPEEDS_MEASURED, ESTIMATE_ODOMETRY, ESTIMATE_DISTURBANCE, REFERENCE,
              GROUND_TRUTH_ODOMETRY, GROUND_TRUTH_DISTURBANCE, WRENCH_DEMANDED, WRENCH_ACHIEVED, DIAGNOSTICS)
