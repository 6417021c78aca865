"""A plant of another stack: plain rclpy + numpy, it imports nothing of quad_gpebo_control or quad_sim.

    python foreign_plant.py --namespace /quad --out result.json [--steps N] [--resend-at K] [--swap]
        [--vehicle paper|hummingbird]

It flies its own vehicle model (a rigid body on a unit quaternion, RK4, rotors at the corners of an X,
thrust ``C_T w|w|`` and reaction torque ``dir C_m w|w|``; the paper's or the Hummingbird's numbers) and
meets the topic
contract the README documents, as a user's bridge would from that text alone:

* publishes ``geometry_msgs/PoseStamped`` on ``pose`` (frame ``world``, ENU, stamp ``k / rate``);
* in lockstep waits for the ``sensor_msgs/JointState`` on ``rotor_speeds`` stamped like the pose, and
  maps the rotors by *name* with the README's layout table (``rotor_1`` back right, ``rotor_2`` front
  left, ``rotor_3`` back left, ``rotor_4`` front right; ``rotor_1`` and ``rotor_2`` turn so that their
  reaction torque is +z); ``--swap`` maps ``rotor_1`` and ``rotor_2`` the wrong way round;
* a pose unanswered for 1 s is published again (the contract's resend);
* at step ``--resend-at`` it publishes the pose it was just answered for once more and records
  whether the answer repeats the command;
* it reads ``wrench/achieved`` (if published) and compares it with its own mixer of the commands.

Writes ``--out`` (JSON): per step the command, the commands' stamps checked against the poses', the
resends, the repeated answer, the largest position error against the paper's helix after 1 s, and the
largest tilt. Takes its ROS domain from the environment, as any ROS 2 process.
"""

import json
import math
import time

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

import foreign
from foreign import stamp_ns

# this stack's vehicles: mass, g, inertia, arm, linear drag, rotational drag, C_T, C_m, largest rotor speed
VEHICLES = {"paper": (2.0, 9.8, (1.25, 1.25, 2.5), 0.35, 0.035, 0.011, 1.105e-5, 1.779e-7, math.inf),
            "hummingbird": (0.5, 9.81, (3.65e-3, 3.68e-3, 7.03e-3), 0.17, 0.2233, 0.0, 5.57e-6, 1.36e-7, 1500.0)}
MASS = G = INERTIA = ARM = K_T = K_C = C_T = C_M = W_MAX = ROTORS = None


def use_vehicle(name):
    """Set this stack's vehicle; its rotors: position (FLU body frame) and the sign of the reaction torque on +z."""
    global MASS, G, INERTIA, ARM, K_T, K_C, C_T, C_M, W_MAX, ROTORS
    MASS, G, inertia, ARM, K_T, K_C, C_T, C_M, W_MAX = VEHICLES[name]
    INERTIA = np.array(inertia)
    d = ARM / math.sqrt(2.0)
    ROTORS = {"front_left": ((d, d), 1.0), "front_right": ((d, -d), -1.0), "back_right": ((-d, -d), 1.0),
              "back_left": ((-d, d), -1.0)}
# the README's table: JointState name -> this stack's rotor
README_LAYOUT = {"rotor_1": "back_right", "rotor_2": "front_left", "rotor_3": "back_left", "rotor_4": "front_right"}


def quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def rotation(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def derivative(s, speeds):
    """s = [p (3), v (3), q (4, x y z w), w (3)]; speeds by this stack's rotor name."""
    v, q, w = s[3:6], s[6:10], s[10:13]
    thrust, torque = 0.0, np.zeros(3)
    for name, ((x, y), sense) in ROTORS.items():
        f = C_T * speeds[name] * abs(speeds[name])
        thrust += f
        torque += np.array([y * f, -x * f, sense * C_M / C_T * f])
    acc = rotation(q) @ np.array([0.0, 0.0, thrust]) / MASS - np.array([0.0, 0.0, G]) - K_T / MASS * v
    torque -= K_C * np.array([ARM, ARM, 1.0]) * w
    w_dot = (torque - np.cross(w, INERTIA * w)) / INERTIA
    q_dot = 0.5 * quat_mul(q, np.array([w[0], w[1], w[2], 0.0]))
    return np.concatenate([v, acc, q_dot, w_dot])


def own_wrench(speeds):
    """This stack's own mixer: collective thrust and body torques of rotor speeds (by rotor)."""
    thrust, torque = 0.0, np.zeros(3)
    for name, ((x, y), sense) in ROTORS.items():
        f = C_T * speeds[name] * abs(speeds[name])
        thrust += f
        torque += np.array([y * f, -x * f, sense * C_M / C_T * f])
    return [thrust, *torque.tolist()]


def step(s, speeds, h):
    k1 = derivative(s, speeds)
    k2 = derivative(s + 0.5 * h * k1, speeds)
    k3 = derivative(s + 0.5 * h * k2, speeds)
    k4 = derivative(s + h * k3, speeds)
    s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    s[6:10] /= np.linalg.norm(s[6:10])
    return s


def main():
    ap = foreign.parser()
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--resend-at", type=int, default=-1)
    ap.add_argument("--swap", action="store_true")
    ap.add_argument("--vehicle", choices=sorted(VEHICLES), default="paper")
    ap.add_argument("--wait", type=float, default=60.0, help="longest wait for the observer and controller [s]")
    a = ap.parse_args()
    use_vehicle(a.vehicle)
    layout = dict(README_LAYOUT)
    if a.swap:
        layout["rotor_1"], layout["rotor_2"] = layout["rotor_2"], layout["rotor_1"]
    ns, period = a.namespace.rstrip("/"), 1.0 / a.rate
    rclpy.init()
    node = rclpy.create_node("foreign_plant")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    pose_pub = node.create_publisher(PoseStamped, f"{ns}/pose", qos)
    inbox, wrenches = [], {}
    node.create_subscription(JointState, f"{ns}/rotor_speeds", inbox.append, qos)
    node.create_subscription(WrenchStamped, f"{ns}/wrench/achieved", lambda m: wrenches.__setitem__(
        stamp_ns(m), [m.wrench.force.z, m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z]), qos)
    deadline = time.monotonic() + a.wait
    while (pose_pub.get_subscription_count() < 1 or node.count_publishers(f"{ns}/rotor_speeds") < 1
           or node.count_subscribers(f"{ns}/estimate/odometry") < 1) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.5)  # let the observer's and controller's own topics match each other
    s = np.zeros(13)
    s[0:3], s[9] = (1.0, 0.0, 2.0), 1.0  # at the helix's start, level, at rest
    out = {"commands": [], "stamps_match": True, "resends": 0, "repeat_equal": None, "names": None,
           "max_error_after_1s": 0.0, "max_tilt_deg": 0.0, "steps": 0}

    def publish(k):
        msg = PoseStamped()
        msg.header.frame_id = "world"
        t_ns = round(k * period * 1e9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = t_ns // 1_000_000_000, t_ns % 1_000_000_000
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in s[0:3])
        q = msg.pose.orientation
        q.x, q.y, q.z, q.w = (float(v) for v in s[6:10])
        pose_pub.publish(msg)
        return t_ns

    def answer(t_ns):
        """The command stamped t_ns (resending the pose after 1 s without one), or None after 10 s."""
        sent = time.monotonic()
        while time.monotonic() - sent < 10.0:
            rclpy.spin_once(node, timeout_sec=0.01)
            while inbox:
                msg = inbox.pop(0)
                if stamp_ns(msg) == t_ns:
                    return msg
                if stamp_ns(msg) > t_ns:
                    out["stamps_match"] = False
            if time.monotonic() - sent > 1.0:
                out["resends"] += 1
                publish(round(t_ns / (period * 1e9)))
                sent = time.monotonic()
        return None

    for k in range(a.steps):
        msg = answer(publish(k))
        if msg is None:
            break
        out["names"] = list(msg.name)
        speeds = {layout[n]: min(float(w), W_MAX) for n, w in zip(msg.name, msg.velocity)}  # motors saturate
        out["commands"].append([float(w) for w in msg.velocity])
        own = own_wrench({layout[n]: float(w) for n, w in zip(msg.name, msg.velocity)})
        out.setdefault("own_wrench", {})[stamp_ns(msg)] = own
        if k == a.resend_at:
            again = answer(publish(k))
            out["repeat_equal"] = again is not None and list(again.velocity) == list(msg.velocity)
        t = k * period
        if t >= 1.0:
            ref = np.array([math.cos(0.5 * t), math.sin(0.5 * t), 0.1 * t + 2.0])
            out["max_error_after_1s"] = max(out["max_error_after_1s"], float(np.abs(s[0:3] - ref).max()))
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, rotation(s[6:10])[2, 2]))))
        out["max_tilt_deg"] = max(out["max_tilt_deg"], tilt)
        for _ in range(4):
            s = step(s, speeds, period / 4)
        out["steps"] = k + 1
        if not np.isfinite(s).all() or tilt > 90.0:
            break
    for _ in range(20):  # the last wrench messages
        rclpy.spin_once(node, timeout_sec=0.01)
    own = out.pop("own_wrench", {})
    common = sorted(set(own) & set(wrenches))
    out["wrenches"] = len(common)
    out["wrench_max_error"] = max((abs(a - b) / max(1.0, abs(a)) for t in common for a, b in zip(own[t], wrenches[t])),
                                  default=None)
    with open(a.out, "w") as f:
        json.dump(out, f)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
