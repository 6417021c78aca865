"""Messages <-> core values: the only module that knows both worlds.

Every function is duck-typed on field names, so it works on rclpy messages
and on messages deserialised by ``rosbags`` alike (arrays may be lists,
``array.array`` or numpy arrays). ``fill_*`` functions write into a message
the caller owns (nodes preallocate one per topic); ``read_*`` functions
validate and return plain Python floats, raising
:class:`~quad_gpebo_control.errors.MessageError` with a short ``reason`` key
(``non_finite``, ``bad_length``, ``bad_names``, ``bad_frame``, ``bad_stamp``,
``bad_quaternion``) on anything unusable.

Conventions (REP-103, REP-105)
------------------------------
* Frames: ``world`` (topics.WORLD_FRAME) is inertial ENU, z up, the paper's
  frame (gravity along -z); ``base_link`` (topics.BODY_FRAME) is the body.
* Attitude: the paper's Z-Y-X Euler angles, ``phi`` roll about x, ``theta``
  pitch about y, ``psi`` yaw about z::

      R = Rz(psi) Ry(theta) Rx(phi)      (body -> world)

  whose third column ``[c_phi s_theta c_psi + s_psi s_phi,
  c_phi s_theta s_psi - c_psi s_phi, c_phi c_theta]`` is the paper's thrust
  direction (:func:`quad_gpebo_control.frames.thrust_direction`). Carried as the unit
  quaternion ``(x, y, z, w)`` of R. Quaternion -> Euler uses the standard ZYX
  formulas (``theta = atan2(-R31, sqrt(R32^2 + R33^2))``, accurate near +-90 deg),
  giving ``phi, psi`` in (-pi, pi]; the caller unwraps yaw against its
  previous value with :func:`unwrap` (the core's yaw is continuous).
* A pose is 6 floats ``[x, y, z, phi, theta, psi]`` (m, rad).
* The core's velocity is 6 floats ``[x', y', z', phi', theta', psi']``: world
  linear velocity (m/s) and Euler-angle rates (rad/s). In
  ``nav_msgs/Odometry`` the twist is in ``child_frame_id`` = ``base_link``
  (REP-105): linear = ``R^T v_world``; angular = body rates::

      p = phi' - s_theta psi'
      q = c_phi theta' + s_phi c_theta psi'
      r = -s_phi theta' + c_phi c_theta psi'

  and back ``phi' = p + t_theta (s_phi q + c_phi r)``,
  ``theta' = c_phi q - s_phi r``, ``psi' = (s_phi q + c_phi r) / c_theta``
  (singular at theta = +-90 deg, which the vehicle never reaches).
* Lumped disturbances eta_2 (``geometry_msgs/AccelStamped``, frame
  ``world``): linear = eta_2 of x, y, z in m/s^2 (world axes); angular =
  eta_2 of phi, theta, psi in rad/s^2. The angular part acts on the
  **Euler-angle accelerations** (phi'', theta'', psi''), as in the paper's
  model: it is *not* a body-frame angular-acceleration vector.
* Rotor speeds (``sensor_msgs/JointState``): names ``rotor_1..rotor_4``
  (topics.ROTOR_NAMES), ``velocity`` = 4 signed speeds in rad/s; ``position``
  and ``effort`` empty. On read the order may differ: values are reordered by
  name.
* Reference (``trajectory_msgs/MultiDOFJointTrajectory``, frame ``world``):
  ``joint_names = ['base_link']``, one point whose ``transforms[0]`` has
  translation ``(x_d, y_d, z_d)`` and rotation ``quat(phi_d, theta_d,
  psi_d)``; ``velocities[0]`` linear = world velocity reference (m/s),
  angular = **Euler-angle rates** ``(phi_d', theta_d', psi_d')`` in rad/s (not
  a body rate); ``accelerations`` empty; ``time_from_start`` zero.
* Stamps: step ``k`` of a run at ``rate`` Hz has stamp ``k * period_ns`` ns
  with ``period_ns = round(1e9 / rate)`` (:func:`period_ns`); the core's time
  is exactly ``t_k = k / rate``. :func:`step_from_stamp` inverts it and
  refuses stamps that are not a multiple of the period.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from quad_gpebo_control.errors import MessageError
from quad_gpebo_control.frames import (  # the convention, written once; re-exported for the message users
    body_rates_to_euler,
    body_twist,
    euler_rates_to_body,
    euler_to_quaternion,
    quaternion_to_euler,
    rotation_matrix,
    unwrap,
    world_velocity,
)

from . import cdr
from .topics import BODY_FRAME, ROTOR_NAMES, WORLD_FRAME

__all__ = [
    "period_ns", "stamp_from_step", "step_from_stamp", "stamp_to_ns", "set_stamp",
    "euler_to_quaternion", "quaternion_to_euler", "unwrap", "rotation_matrix",
    "euler_rates_to_body", "body_rates_to_euler",
    "fill_pose", "read_pose", "fill_pose_stamped", "read_pose_stamped",
    "fill_odometry", "read_odometry", "fill_accel", "read_accel",
    "fill_rotor_speeds", "read_rotor_speeds", "fill_reference", "read_reference",
    "fill_clock", "new_reference",
    "step_from_bytes", "clock_bytes", "pose_stamped_bytes", "pose_stamped_from_bytes", "odometry_bytes",
    "odometry_from_bytes", "accel_bytes", "accel_from_bytes", "rotor_speeds_bytes", "rotor_speeds_from_bytes",
    "reference_bytes", "reference_from_bytes",
]

_isfinite = math.isfinite
_QUAT_TOLERANCE = 1e-3  # |q| must be 1 within this (then it is normalised)


# --------------------------------------------------------------------------
# Stamps
# --------------------------------------------------------------------------

def period_ns(rate: float) -> int:
    """Control period in integer nanoseconds, ``round(1e9 / rate)``."""
    return int(round(1e9 / float(rate)))


def stamp_from_step(k: int, period: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of step ``k`` (stamp ``k * period`` ns)."""
    return divmod(int(k) * int(period), 1_000_000_000)


def stamp_to_ns(stamp: Any) -> int:
    """A ``builtin_interfaces/Time`` (``sec``, ``nanosec``) in integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def step_from_stamp(stamp: Any, period: int) -> int:
    """Step index of a stamp; MessageError ``bad_stamp`` if not a non-negative multiple of ``period``."""
    ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    k, rest = divmod(ns, period)
    if rest or ns < 0:
        raise MessageError("bad_stamp", f"{ns} ns is not a step of the {period} ns period")
    return k


def set_stamp(header: Any, k: int, period: int, frame_id: str = WORLD_FRAME) -> None:
    """Stamp ``header`` with step ``k`` and set its frame."""
    sec, nanosec = divmod(k * period, 1_000_000_000)
    stamp = header.stamp
    stamp.sec = sec
    stamp.nanosec = nanosec
    header.frame_id = frame_id


def fill_clock(msg: Any, k: int, period: int) -> None:
    """``rosgraph_msgs/Clock`` at step ``k``."""
    sec, nanosec = divmod(k * period, 1_000_000_000)
    msg.clock.sec = sec
    msg.clock.nanosec = nanosec


# --------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------

def _finite(values: Sequence[float], what: str) -> None:
    for v in values:
        if not _isfinite(v):
            raise MessageError("non_finite", f"{what} holds {v!r}")


def _frame(header: Any, expected: str, what: str = "header.frame_id") -> None:
    if header.frame_id != expected:
        raise MessageError("bad_frame", f"{what} is {header.frame_id!r}, expected {expected!r}")


def _length(seq: Any, n: int, what: str) -> None:
    if len(seq) != n:
        raise MessageError("bad_length", f"{what} has {len(seq)} elements, expected {n}")


def _read_quaternion(q: Any) -> tuple[float, float, float]:
    return _euler_of(float(q.x), float(q.y), float(q.z), float(q.w))


def _euler_of(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    _finite((x, y, z, w), "orientation")
    n2 = x * x + y * y + z * z + w * w
    if abs(n2 - 1.0) > 1e-12:
        if not abs(math.sqrt(n2) - 1.0) <= _QUAT_TOLERANCE:
            raise MessageError("bad_quaternion", f"|q| = {math.sqrt(n2):.6g}, expected 1")
        n = math.sqrt(n2)
        x, y, z, w = x / n, y / n, z / n, w / n
    return quaternion_to_euler(x, y, z, w)


def _set_quaternion(q: Any, phi: float, theta: float, psi: float) -> None:
    q.x, q.y, q.z, q.w = euler_to_quaternion(phi, theta, psi)


# --------------------------------------------------------------------------
# Pose
# --------------------------------------------------------------------------

def fill_pose(msg: Any, pose: Sequence[float]) -> None:
    """``geometry_msgs/Pose`` from ``[x, y, z, phi, theta, psi]``."""
    p = msg.position
    p.x, p.y, p.z = float(pose[0]), float(pose[1]), float(pose[2])
    _set_quaternion(msg.orientation, pose[3], pose[4], pose[5])


def read_pose(msg: Any) -> list[float]:
    """``[x, y, z, phi, theta, psi]`` of a ``geometry_msgs/Pose`` (psi wrapped to (-pi, pi])."""
    p, q = msg.position, msg.orientation
    return _pose_values((p.x, p.y, p.z, q.x, q.y, q.z, q.w))


def _pose_values(v: Sequence[float]) -> list[float]:
    """Pose from ``(x, y, z, qx, qy, qz, qw)``, validated."""
    x, y, z = float(v[0]), float(v[1]), float(v[2])
    _finite((x, y, z), "position")
    phi, theta, psi = _euler_of(float(v[3]), float(v[4]), float(v[5]), float(v[6]))
    return [x, y, z, phi, theta, psi]


def fill_pose_stamped(msg: Any, k: int, period: int, pose: Sequence[float]) -> None:
    """``geometry_msgs/PoseStamped`` of step ``k``, frame ``world``."""
    set_stamp(msg.header, k, period, WORLD_FRAME)
    fill_pose(msg.pose, pose)


def read_pose_stamped(msg: Any) -> list[float]:
    """Pose of a ``PoseStamped`` in frame ``world`` (MessageError otherwise)."""
    _frame(msg.header, WORLD_FRAME)
    return read_pose(msg.pose)


# --------------------------------------------------------------------------
# Odometry
# --------------------------------------------------------------------------

def fill_odometry(msg: Any, k: int, period: int, pose: Sequence[float], velocity: Sequence[float]) -> None:
    """``nav_msgs/Odometry``: pose in ``world``, twist in ``base_link`` (REP-105).

    ``velocity`` is the core's ``[x', y', z', phi', theta', psi']`` (world
    velocity, Euler-angle rates); covariances are left as they are (zeros:
    unknown).
    """
    set_stamp(msg.header, k, period, WORLD_FRAME)
    msg.child_frame_id = BODY_FRAME
    pm = msg.pose.pose
    pos = pm.position
    pos.x, pos.y, pos.z = float(pose[0]), float(pose[1]), float(pose[2])
    _set_quaternion(pm.orientation, pose[3], pose[4], pose[5])
    t = _body_twist(pose, velocity)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = t


def _body_twist(pose: Sequence[float], velocity: Sequence[float]) -> tuple[float, ...]:
    """``(R^T v, p, q, r)`` from the core's velocity (:func:`quad_gpebo_control.frames.body_twist`)."""
    return body_twist(pose[3:6], velocity)


def read_odometry(msg: Any) -> tuple[list[float], list[float]]:
    """``(pose, velocity)`` of an Odometry (frames ``world`` / ``base_link``).

    ``velocity`` is back in the core's form: world linear velocity and
    Euler-angle rates.
    """
    _frame(msg.header, WORLD_FRAME)
    if msg.child_frame_id != BODY_FRAME:
        raise MessageError("bad_frame", f"child_frame_id is {msg.child_frame_id!r}, expected {BODY_FRAME!r}")
    pose = read_pose(msg.pose.pose)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    return pose, _core_velocity(pose, (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z))


def _core_velocity(pose: Sequence[float], twist: Sequence[float]) -> list[float]:
    """World velocity + Euler rates from a body twist ``(u, v, w, p, q, r)`` at ``pose``
    (:func:`quad_gpebo_control.frames.world_velocity`), validated."""
    twist = [float(a) for a in twist]
    _finite(twist, "twist")
    out = list(world_velocity(pose[3:6], twist))
    _finite(out, "velocity (from the twist)")  # a huge finite twist can overflow (or theta = +-90 deg)
    return out


# --------------------------------------------------------------------------
# Disturbance (AccelStamped)
# --------------------------------------------------------------------------

def fill_accel(msg: Any, k: int, period: int, eta: Sequence[float]) -> None:
    """``geometry_msgs/AccelStamped`` of eta_2: linear m/s^2 (world), angular rad/s^2 (Euler-angle accelerations)."""
    set_stamp(msg.header, k, period, WORLD_FRAME)
    lin, ang = msg.accel.linear, msg.accel.angular
    lin.x, lin.y, lin.z = float(eta[0]), float(eta[1]), float(eta[2])
    ang.x, ang.y, ang.z = float(eta[3]), float(eta[4]), float(eta[5])


def read_accel(msg: Any) -> list[float]:
    """eta_2 (6) of an AccelStamped in frame ``world``."""
    _frame(msg.header, WORLD_FRAME)
    lin, ang = msg.accel.linear, msg.accel.angular
    return _values6((lin.x, lin.y, lin.z, ang.x, ang.y, ang.z), "accel")


# --------------------------------------------------------------------------
# Rotor speeds (JointState)
# --------------------------------------------------------------------------

def fill_rotor_speeds(msg: Any, k: int, period: int, omega: Sequence[float]) -> None:
    """``sensor_msgs/JointState``: names rotor_1..rotor_4, velocity = signed rad/s."""
    set_stamp(msg.header, k, period, "")
    msg.name = list(ROTOR_NAMES)
    msg.velocity = [float(omega[0]), float(omega[1]), float(omega[2]), float(omega[3])]


_ROTOR_INDEX = {name: i for i, name in enumerate(ROTOR_NAMES)}


def read_rotor_speeds(msg: Any) -> list[float]:
    """4 rotor speeds [rad/s] in ROTOR_NAMES order (reordered by name if needed)."""
    return _rotor_values(list(msg.name), msg.velocity)


def _rotor_values(names: list, velocity: Sequence[float]) -> list[float]:
    _length(names, 4, "name")
    _length(velocity, 4, "velocity")
    omega = [float(v) for v in velocity]
    _finite(omega, "velocity")
    if names == list(ROTOR_NAMES):
        return omega
    if sorted(names) != sorted(ROTOR_NAMES):
        raise MessageError("bad_names", f"names are {names}, expected {list(ROTOR_NAMES)} in any order")
    out = [0.0] * 4
    for name, w in zip(names, omega):
        out[_ROTOR_INDEX[name]] = w
    return out


# --------------------------------------------------------------------------
# Reference (MultiDOFJointTrajectory)
# --------------------------------------------------------------------------

def fill_reference(msg: Any, k: int, period: int, reference: Sequence[float], rate: Sequence[float]) -> None:
    """Reference of step ``k`` into a MultiDOFJointTrajectory with one point and one transform.

    ``msg.points`` must already hold one point with one transform and one
    velocity (the node preallocates it; see :func:`new_reference`).
    """
    set_stamp(msg.header, k, period, WORLD_FRAME)
    point = msg.points[0]
    tf = point.transforms[0]
    tr = tf.translation
    tr.x, tr.y, tr.z = float(reference[0]), float(reference[1]), float(reference[2])
    _set_quaternion(tf.rotation, reference[3], reference[4], reference[5])
    tw = point.velocities[0]
    lin, ang = tw.linear, tw.angular
    lin.x, lin.y, lin.z = float(rate[0]), float(rate[1]), float(rate[2])
    ang.x, ang.y, ang.z = float(rate[3]), float(rate[4]), float(rate[5])


def new_reference(msg_class: Any, point_class: Any, transform_class: Any, twist_class: Any) -> Any:
    """An empty reference message of the right shape (classes passed in: this module imports no rclpy)."""
    msg = msg_class()
    msg.joint_names = [BODY_FRAME]
    point = point_class()
    point.transforms = [transform_class()]
    point.velocities = [twist_class()]
    point.accelerations = []
    msg.points = [point]
    return msg


def read_reference(msg: Any) -> tuple[list[float], list[float]]:
    """``(reference, reference_rate)`` (6 + 6) of a reference message."""
    _frame(msg.header, WORLD_FRAME)
    _reference_names(list(msg.joint_names))
    _length(msg.points, 1, "points")
    point = msg.points[0]
    _length(point.transforms, 1, "points[0].transforms")
    _length(point.velocities, 1, "points[0].velocities")
    tr, q = point.transforms[0].translation, point.transforms[0].rotation
    lin, ang = point.velocities[0].linear, point.velocities[0].angular
    return _pose_values((tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w)), _values6(
        (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z), "velocities[0]")


def _reference_names(names: list) -> None:
    if names != [BODY_FRAME]:
        raise MessageError("bad_names", f"joint_names are {names}, expected [{BODY_FRAME!r}]")


def _values6(v: Sequence[float], what: str) -> list[float]:
    out = [float(a) for a in v]
    _finite(out, what)
    return out


# --------------------------------------------------------------------------
# Raw CDR bytes (the nodes' fast path, same conventions and validation)
# --------------------------------------------------------------------------
# The nodes subscribe with ``raw=True`` and publish bytes (see :mod:`.cdr`:
# building rclpy message objects costs more than the control law). Each
# ``*_bytes`` function returns what ``rclpy.serialization.serialize_message``
# of the matching ``fill_*`` message deserialises to; each ``*_from_bytes``
# returns ``(k, values...)`` exactly as ``step_from_stamp`` + ``read_*`` do.

_POSE_T = cdr.pose_stamped_template(WORLD_FRAME)
_ODOM_T = cdr.odometry_template(WORLD_FRAME, BODY_FRAME)
_ACCEL_T = cdr.accel_stamped_template(WORLD_FRAME)
_ROTOR_T = cdr.joint_state_template("", ROTOR_NAMES)
_REF_T = cdr.reference_template(WORLD_FRAME, BODY_FRAME)
_CLOCK_T = cdr.clock_template()


def _step_of(sec: int, nanosec: int, period: int) -> int:
    ns = sec * 1_000_000_000 + nanosec
    k, rest = divmod(ns, period)
    if rest or ns < 0:
        raise MessageError("bad_stamp", f"{ns} ns is not a step of the {period} ns period")
    return k


def _frame_is(frame: str, expected: str, what: str = "header.frame_id") -> None:
    if frame != expected:
        raise MessageError("bad_frame", f"{what} is {frame!r}, expected {expected!r}")


def step_from_bytes(data: bytes, period: int) -> int:
    """Step of a raw message's header stamp (or of a Clock)."""
    return _step_of(*cdr.decode_stamp(data), period)


def clock_bytes(k: int, period: int) -> bytes:
    """``rosgraph_msgs/Clock`` of step ``k``."""
    return _CLOCK_T.encode(*divmod(k * period, 1_000_000_000))


def pose_stamped_bytes(k: int, period: int, pose: Sequence[float]) -> bytes:
    """As :func:`fill_pose_stamped`."""
    return _POSE_T.encode(*divmod(k * period, 1_000_000_000),
                          (float(pose[0]), float(pose[1]), float(pose[2]),
                           *euler_to_quaternion(pose[3], pose[4], pose[5])))


def _fields(template: cdr.Template, general, data: bytes) -> tuple:
    """``(sec, nanosec, *groups)`` of ``data``: the template's fast path, else the general decoder ``general``
    (which checks what the template holds fixed: frames, names, sizes) in the same shape."""
    fast = template.decode_fast(data)
    return fast if fast is not None else general(data)


def _in_world(decoder):
    """The general decoder of a Header + doubles message in frame ``world``: ``(sec, nanosec, values)``."""
    def general(data: bytes) -> tuple:
        sec, nanosec, frame, values = decoder(data)
        _frame_is(frame, WORLD_FRAME)
        return sec, nanosec, values
    return general


_general_pose = _in_world(cdr.decode_pose_stamped)
_general_accel = _in_world(cdr.decode_accel_stamped)


def pose_stamped_from_bytes(data: bytes, period: int) -> tuple[int, list[float]]:
    """As :func:`read_pose_stamped`: ``(k, pose)``."""
    sec, nanosec, values = _fields(_POSE_T, _general_pose, data)
    return _step_of(sec, nanosec, period), _pose_values(values)


def odometry_bytes(k: int, period: int, pose: Sequence[float], velocity: Sequence[float]) -> bytes:
    """As :func:`fill_odometry` (zero covariances)."""
    return _ODOM_T.encode(*divmod(k * period, 1_000_000_000),
                          (float(pose[0]), float(pose[1]), float(pose[2]),
                           *euler_to_quaternion(pose[3], pose[4], pose[5])),
                          _body_twist(pose, velocity))


def _general_odometry(data: bytes) -> tuple:
    sec, nanosec, frame, child, pose7, twist = cdr.decode_odometry(data)
    _frame_is(frame, WORLD_FRAME)
    _frame_is(child, BODY_FRAME, "child_frame_id")
    return sec, nanosec, pose7, twist


def odometry_from_bytes(data: bytes, period: int) -> tuple[int, list[float], list[float]]:
    """As :func:`read_odometry`: ``(k, pose, velocity)``."""
    sec, nanosec, pose7, twist = _fields(_ODOM_T, _general_odometry, data)
    pose = _pose_values(pose7)
    return _step_of(sec, nanosec, period), pose, _core_velocity(pose, twist)


def accel_bytes(k: int, period: int, eta: Sequence[float]) -> bytes:
    """As :func:`fill_accel`."""
    return _ACCEL_T.encode(*divmod(k * period, 1_000_000_000), [float(v) for v in eta[:6]])


def accel_from_bytes(data: bytes, period: int) -> tuple[int, list[float]]:
    """As :func:`read_accel`: ``(k, eta)``."""
    sec, nanosec, values = _fields(_ACCEL_T, _general_accel, data)
    return _step_of(sec, nanosec, period), _values6(values, "accel")


def rotor_speeds_bytes(k: int, period: int, omega: Sequence[float]) -> bytes:
    """As :func:`fill_rotor_speeds`."""
    return _ROTOR_T.encode(*divmod(k * period, 1_000_000_000), [float(w) for w in omega[:4]])


def rotor_speeds_from_bytes(data: bytes, period: int) -> tuple[int, list[float]]:
    """As :func:`read_rotor_speeds`: ``(k, omega)`` in ROTOR_NAMES order."""
    fast = _ROTOR_T.decode_fast(data)
    if fast is not None:
        sec, nanosec, velocity = fast
        omega = list(velocity)
        _finite(omega, "velocity")
        return _step_of(sec, nanosec, period), omega
    sec, nanosec, _frame_id, names, _position, velocity, _effort = cdr.decode_joint_state(data)
    return _step_of(sec, nanosec, period), _rotor_values(names, velocity)


def reference_bytes(k: int, period: int, reference: Sequence[float], rate: Sequence[float]) -> bytes:
    """As :func:`fill_reference`."""
    return _REF_T.encode(*divmod(k * period, 1_000_000_000),
                         (float(reference[0]), float(reference[1]), float(reference[2]),
                          *euler_to_quaternion(reference[3], reference[4], reference[5])),
                         [float(v) for v in rate[:6]])


def _general_reference(data: bytes) -> tuple:
    sec, nanosec, frame, names, points = cdr.decode_reference(data)
    _frame_is(frame, WORLD_FRAME)
    _reference_names(names)
    _length(points, 1, "points")
    transforms, velocities, _acc = points[0]
    _length(transforms, 1, "points[0].transforms")
    _length(velocities, 1, "points[0].velocities")
    return sec, nanosec, transforms[0], velocities[0]


def reference_from_bytes(data: bytes, period: int) -> tuple[int, list[float], list[float]]:
    """As :func:`read_reference`: ``(k, reference, reference_rate)``."""
    sec, nanosec, transform, velocity = _fields(_REF_T, _general_reference, data)
    return _step_of(sec, nanosec, period), _pose_values(transform), _values6(velocity, "velocities[0]")
