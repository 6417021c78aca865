"""Messages <-> core values, one table entry per topic: the only module that knows both worlds.

Every topic of the contract (:mod:`.topics`) that carries numbers has one
:class:`TopicCodec` in :data:`CODECS`, which states its message type, its
frames, its wire layout (:mod:`.cdr` fields in ``.msg`` order) and the
message we publish on it, and from these builds

* ``encode(k, period, *values) -> bytes``: the CDR message of step ``k``
  (a pre-serialised template with the numbers patched in: what
  ``rclpy.serialization.serialize_message`` of the same message gives, with
  zero padding);
* ``decode(data, period) -> (k, *values)``: validated core values of CDR
  bytes (the template's fast path for what we publish, the general decoder
  for any other message of the type, e.g. rmw's undefined padding, other
  frame strings, reordered rotor names), or
  :class:`~quad_gpebo_control.errors.MessageError` with a ``reason``.

The nodes (raw subscriptions, bytes publishers), the recorder's time line
(:func:`stamp_reader`), bag evaluation, export and replay all go through it.

Checks, in this order (the first fault found is the reason reported):
``malformed`` (not little-endian CDR, truncated), then what our messages hold
fixed, in field order (``bad_frame`` a frame id, ``bad_names`` joint names,
``bad_length`` a sequence size), then ``bad_stamp`` (not a non-negative
multiple of the period), then the values (``non_finite``,
``bad_quaternion``; rotor names not a permutation of ``rotor_1..4``:
``bad_names``).

Conventions (REP-103, REP-105; the maths is :mod:`quad_gpebo_control.frames`)
-----------------------------------------------------------------------------
* Frames: ``world`` (topics.WORLD_FRAME) is inertial ENU, z up, the paper's
  frame (gravity along -z); ``base_link`` (topics.BODY_FRAME) is the body.
* Attitude: the paper's Z-Y-X Euler angles ``R = Rz(psi) Ry(theta) Rx(phi)``
  (body -> world), carried as the unit quaternion ``(x, y, z, w)`` of R
  (:func:`~quad_gpebo_control.frames.euler_to_quaternion`); read back with
  :func:`~quad_gpebo_control.frames.quaternion_to_euler` (``phi, psi`` in
  (-pi, pi]; the caller unwraps yaw with
  :func:`~quad_gpebo_control.frames.unwrap`). A quaternion whose norm is 1
  within 1e-3 is normalised first, any other is ``bad_quaternion``.
* A pose is 6 floats ``[x, y, z, phi, theta, psi]`` (m, rad).
* The core's velocity is 6 floats ``[x', y', z', phi', theta', psi']``: world
  linear velocity (m/s) and Euler-angle rates (rad/s). In
  ``nav_msgs/Odometry`` the twist is in ``child_frame_id`` = ``base_link``
  (REP-105): linear = ``R^T v_world``, angular = body rates ``(p, q, r)``
  (:func:`~quad_gpebo_control.frames.body_twist` and back
  :func:`~quad_gpebo_control.frames.world_velocity`; singular at theta = +-90
  deg, where the result is refused as ``non_finite``). Covariances are zero.
* Lumped disturbances eta_2 (``geometry_msgs/AccelStamped``, frame
  ``world``): linear = eta_2 of x, y, z in m/s^2 (world axes); angular =
  eta_2 of phi, theta, psi in rad/s^2, on the **Euler-angle accelerations**
  (the paper's model), *not* a body-frame angular acceleration.
* Rotor speeds (``sensor_msgs/JointState``, frame id not checked): names
  ``rotor_1..rotor_4`` (topics.ROTOR_NAMES), ``velocity`` = 4 signed speeds
  in rad/s; ``position`` and ``effort`` empty (ignored on read). On read the
  names may come in any order: values are reordered by name. ``rotor_j`` is
  the core's rotor ``rotors.order[j-1]`` (:func:`rotor_speeds_codec`; the
  default order is the paper's numbering, see docs/vehicles.md).
* Reference (``trajectory_msgs/MultiDOFJointTrajectory``, frame ``world``):
  ``joint_names = ['base_link']``, one point whose ``transforms[0]`` has
  translation ``(x_d, y_d, z_d)`` and rotation ``quat(phi_d, theta_d,
  psi_d)``; ``velocities[0]`` linear = world velocity reference (m/s),
  angular = **Euler-angle rates** ``(phi_d', theta_d', psi_d')`` in rad/s;
  ``accelerations`` empty (ignored on read); ``time_from_start`` zero.
* Stamps: step ``k`` of a run at ``rate`` Hz has stamp ``k * period_ns`` ns
  with ``period_ns = round(1e9 / rate)`` (:func:`period_ns`); the core's time
  is exactly ``t_k = k / rate``. ``decode(data, 1)`` gives the stamp in ns as
  ``k`` (any stamp is a multiple of 1 ns): what the bag tools use.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

from quad_gpebo_control.errors import MessageError
from quad_gpebo_control.frames import body_twist, euler_to_quaternion, quaternion_to_euler, world_velocity

from . import cdr, topics
from .cdr import SLOT, Doubles, DoubleSeq, Seq, String, Strings, Time
from .topic_codec import Free, Passed, TopicCodec, period_ns, stamp_from_step, step
from .topics import BODY_FRAME, ROTOR_NAMES, WORLD_FRAME

__all__ = ["TopicCodec", "CODECS", "BY_TYPE", "POSE", "ODOMETRY", "DISTURBANCE", "ROTOR_SPEEDS", "REFERENCE",
           "CLOCK", "Free", "Passed", "period_ns", "stamp_from_step", "step", "stamp_reader", "RotorOrder",
           "rotor_speeds_codec"]

_isfinite = math.isfinite
_QUAT_TOLERANCE = 1e-3  # |q| must be 1 within this (then it is normalised)


# --------------------------------------------------------------------------
# Values: validation and the frame conversions (frames.py)
# --------------------------------------------------------------------------

def _finite(values: Sequence[float], what: str) -> None:
    for v in values:
        if not _isfinite(v):
            raise MessageError("non_finite", f"{what} holds {v!r}")


def _pose7(pose: Sequence[float]) -> tuple[float, ...]:
    """``(x, y, z, qx, qy, qz, qw)`` of a core pose."""
    return (float(pose[0]), float(pose[1]), float(pose[2]), *euler_to_quaternion(pose[3], pose[4], pose[5]))


def _pose_values(v: Sequence[float]) -> list[float]:
    """Core pose from ``(x, y, z, qx, qy, qz, qw)``, validated (quaternion normalised within tolerance)."""
    x, y, z = float(v[0]), float(v[1]), float(v[2])
    _finite((x, y, z), "position")
    qx, qy, qz, qw = float(v[3]), float(v[4]), float(v[5]), float(v[6])
    _finite((qx, qy, qz, qw), "orientation")
    n2 = qx * qx + qy * qy + qz * qz + qw * qw
    if abs(n2 - 1.0) > 1e-12:
        if not abs(math.sqrt(n2) - 1.0) <= _QUAT_TOLERANCE:
            raise MessageError("bad_quaternion", f"|q| = {math.sqrt(n2):.6g}, expected 1")
        n = math.sqrt(n2)
        qx, qy, qz, qw = qx / n, qy / n, qz / n, qw / n
    return [x, y, z, *quaternion_to_euler(qx, qy, qz, qw)]


def _core_velocity(pose: Sequence[float], twist: Sequence[float]) -> list[float]:
    """World velocity + Euler rates from a body twist ``(u, v, w, p, q, r)`` at ``pose``, validated."""
    twist = [float(a) for a in twist]
    _finite(twist, "twist")
    out = list(world_velocity(pose[3:6], twist))
    _finite(out, "velocity (from the twist)")  # a huge finite twist can overflow (or theta = +-90 deg)
    return out


def _values6(v: Sequence[float], what: str) -> list[float]:
    out = [float(a) for a in v]
    _finite(out, what)
    return out


_ROTOR_INDEX = {name: i for i, name in enumerate(ROTOR_NAMES)}


def _rotor_values(velocity: Sequence[float], names: list | None = None) -> tuple[list[float]]:
    """4 rotor speeds in ROTOR_NAMES order; ``names`` None: they are ROTOR_NAMES (the fast path)."""
    if names is None:
        omega = list(velocity)
        _finite(omega, "velocity")
        return (omega,)
    if len(names) != 4:
        raise MessageError("bad_length", f"name has {len(names)} elements, expected 4")
    omega = [float(v) for v in velocity]
    _finite(omega, "velocity")
    if names == list(ROTOR_NAMES):
        return (omega,)
    if sorted(names) != sorted(ROTOR_NAMES):
        raise MessageError("bad_names", f"names are {names}, expected {list(ROTOR_NAMES)} in any order")
    out = [0.0] * 4
    for name, w in zip(names, omega):
        out[_ROTOR_INDEX[name]] = w
    return (out,)


def _odometry_values(pose7: Sequence[float], twist: Sequence[float]) -> tuple[list[float], list[float]]:
    pose = _pose_values(pose7)
    return pose, _core_velocity(pose, twist)


# --------------------------------------------------------------------------
# The table
# --------------------------------------------------------------------------

def _header(frame) -> dict:
    return {"header.stamp": SLOT, "header.frame_id": frame}


HEADER = (Time("header.stamp"), String("header.frame_id"))  # std_msgs/Header, flattened (fewer dicts to build)

POSE = TopicCodec(
    (topics.POSE,),
    (*HEADER, Doubles("pose", 7)),  # Pose: Point (3), Quaternion (4)
    {**_header(WORLD_FRAME), "pose": SLOT},
    lambda pose: (_pose7(pose),),
    lambda pose7: (_pose_values(pose7),))
"""``(k, pose)``; encode ``(k, period, pose)``."""

ODOMETRY = TopicCodec(
    (topics.ESTIMATE_ODOMETRY, topics.GROUND_TRUTH_ODOMETRY),
    (*HEADER, String("child_frame_id"), Doubles("pose", 7), Doubles("pose_covariance", 36, skip=True),
     Doubles("twist", 6), Doubles("twist_covariance", 36, skip=True)),  # Twist: linear (3), angular (3)
    {**_header(WORLD_FRAME), "child_frame_id": BODY_FRAME, "pose": SLOT, "twist": SLOT},
    lambda pose, velocity: (_pose7(pose), body_twist(pose[3:6], velocity)),
    _odometry_values)
"""``(k, pose, velocity)`` (the core's velocity: world linear, Euler-angle rates); encode the same."""

DISTURBANCE = TopicCodec(
    (topics.ESTIMATE_DISTURBANCE, topics.GROUND_TRUTH_DISTURBANCE),
    (*HEADER, Doubles("accel", 6)),  # Accel: linear (3), angular (3)
    {**_header(WORLD_FRAME), "accel": SLOT},
    lambda eta: ([float(v) for v in eta[:6]],),
    lambda accel: (_values6(accel, "accel"),))
"""``(k, eta_2)``; encode ``(k, period, eta_2)``."""

ROTOR_SPEEDS = TopicCodec(
    (topics.ROTOR_SPEEDS, topics.ROTOR_SPEEDS_MEASURED),
    (*HEADER, Strings("name"), DoubleSeq("position"), DoubleSeq("velocity"), DoubleSeq("effort")),
    {**_header(Free("")), "name": Passed(ROTOR_NAMES), "position": Free(0), "velocity": 4, "effort": Free(0)},
    lambda omega: ([float(w) for w in omega[:4]],),
    _rotor_values)
"""``(k, omega)`` in ROTOR_NAMES order; encode ``(k, period, omega)``. The commands (``rotor_speeds``) and the
rotors' measured speeds (``rotor_speeds/measured``): the same message, numbering and codec."""



class RotorOrder:
    """:data:`ROTOR_SPEEDS` with the topic's rotor numbering of ``rotors.order`` (a permutation of 1..4).

    The topic's ``rotor_j`` (``velocity[j-1]``) carries the core's rotor ``order[j-1]``: ``encode``
    takes the core's four speeds, ``decode`` returns them, so the nodes see the core's numbering.
    """

    def __init__(self, order: Sequence[int]):
        self.order = [int(o) - 1 for o in order]
        if sorted(self.order) != [0, 1, 2, 3]:
            raise ValueError(f"rotor order {list(order)} is not a permutation of 1, 2, 3, 4")

    def encode(self, k: int, period: int, omega) -> bytes:
        return ROTOR_SPEEDS.encode(k, period, [omega[i] for i in self.order])

    def decode(self, data, period: int = 1):
        k, topic = ROTOR_SPEEDS.decode(data, period)
        core = [0.0] * 4
        for j, i in enumerate(self.order):
            core[i] = topic[j]
        return k, core


def rotor_speeds_codec(order: Sequence[int] = (1, 2, 3, 4)):
    """The rotor_speeds codec for ``rotors.order``: :data:`ROTOR_SPEEDS` itself for the paper's numbering."""
    return ROTOR_SPEEDS if list(order) == [1, 2, 3, 4] else RotorOrder(order)


_TWIST = (Doubles("twist", 6),)
REFERENCE = TopicCodec(
    (topics.REFERENCE,),
    (*HEADER, Strings("joint_names"),
     Seq("points", (Seq("transforms", (Doubles("transform", 7),)),  # Transform: translation (3), rotation (4)
                    Seq("velocities", _TWIST), Seq("accelerations", _TWIST), Time("time_from_start", skip=True)))),
    {**_header(WORLD_FRAME), "joint_names": [BODY_FRAME],
     "points": [{"transforms": [{"transform": SLOT}], "velocities": [{"twist": SLOT}], "accelerations": Free([]),
                 "time_from_start": None}]},
    lambda reference, rate: (_pose7(reference), [float(v) for v in rate[:6]]),
    lambda transform, twist: (_pose_values(transform), _values6(twist, "velocities[0]")))
"""``(k, reference, reference_rate)``; encode the same."""

def _wrench_values(wrench: Sequence[float]) -> list[float]:
    """``U = [U1, U2, U3, U4]`` from a wrench ``(force x, y, z, torque x, y, z)`` (force z is U1), validated."""
    w = _values6(wrench, "wrench")
    return [w[2], w[3], w[4], w[5]]


WRENCH = TopicCodec(
    (topics.WRENCH_DEMANDED, topics.WRENCH_ACHIEVED),
    (*HEADER, Doubles("wrench", 6)),  # Wrench: force (3), torque (3)
    {**_header(BODY_FRAME), "wrench": SLOT},
    lambda u: ([0.0, 0.0, float(u[0]), float(u[1]), float(u[2]), float(u[3])],),
    lambda wrench: (_wrench_values(wrench),))
"""``(k, U)`` with ``U = [U1, U2, U3, U4]`` (force z [N], torques [N m], body FLU); encode ``(k, period, U)``."""

CLOCK = TopicCodec(
    (topics.CLOCK,),
    (Time("clock"),),
    {"clock": SLOT},
    lambda: (),
    lambda: ())
"""``(k,)``; encode ``(k, period)``."""

CODECS: dict[topics.Topic, TopicCodec] = {t: c for c in (POSE, ODOMETRY, DISTURBANCE, ROTOR_SPEEDS, REFERENCE, WRENCH,
                                                          CLOCK)
                                          for t in c.topics}
"""The table: every topic of the contract that carries numbers -> its codec (all but diagnostics)."""

BY_TYPE: dict[str, TopicCodec] = {c.type: c for c in CODECS.values()}


# --------------------------------------------------------------------------
# The recorder's time line
# --------------------------------------------------------------------------

_STAMP_TYPES = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


def stamp_reader(msgtype: str, typestore=None) -> Callable | None:
    """A function ``cdr_bytes -> stamp ns`` if ``msgtype`` begins with a stamp, else ``None``.

    The table's types do; another type does if its first field (looked up in
    ``typestore``, a rosbags typestore, when given) is a ``std_msgs/Header`` or a
    ``builtin_interfaces/Time``. The stamp is the int32 sec + uint32 nanosec
    right after the 4-byte CDR encapsulation header (either endianness), read
    without deserialising.
    """
    if msgtype in BY_TYPE:
        return cdr.leading_stamp_ns
    if typestore is None:
        return None
    try:
        fields = typestore.fielddefs[msgtype][1]
    except KeyError:
        return None
    if not fields:
        return None
    _name, (_kind, first) = fields[0]
    return cdr.leading_stamp_ns if first in _STAMP_TYPES else None
