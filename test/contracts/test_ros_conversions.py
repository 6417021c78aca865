"""Messages <-> core values: conventions, round trips, validation (no DDS)."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from quad_gpebo_control.errors import MessageError
from quad_gpebo_control.frames import thrust_direction
from quad_gpebo_control.ros import cdr
from quad_gpebo_control.ros import conversions as conv
from quad_gpebo_control.ros.topics import BODY_FRAME, ROTOR_NAMES, WORLD_FRAME

geometry_msgs = pytest.importorskip("geometry_msgs.msg")
from geometry_msgs.msg import AccelStamped, PoseStamped, Transform, Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint  # noqa: E402

PERIOD = conv.period_ns(1000.0)
RNG = random.Random(20261213)


def random_angles(n=200, max_pitch=math.radians(80.0)):
    return [(RNG.uniform(-math.pi, math.pi), RNG.uniform(-max_pitch, max_pitch), RNG.uniform(-math.pi, math.pi))
            for _ in range(n)]


def random_pose():
    phi, theta, psi = random_angles(1)[0]
    return [RNG.uniform(-5, 5), RNG.uniform(-5, 5), RNG.uniform(0, 10), phi, theta, psi]


def random_vector(n, scale=3.0):
    return [RNG.uniform(-scale, scale) for _ in range(n)]


def quat_matrix(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def new_reference():
    return conv.new_reference(MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint, Transform, Twist)


# ----------------------------------------------------------------------------- attitude

@pytest.mark.parametrize("angles", random_angles())
def test_euler_quaternion_round_trip(angles):
    q = conv.euler_to_quaternion(*angles)
    assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-14)
    back = conv.quaternion_to_euler(*q)
    assert back == pytest.approx(angles, abs=1e-12)


@pytest.mark.parametrize("angles", random_angles(50))
def test_quaternion_is_rz_ry_rx_and_its_third_column_is_the_thrust_direction(angles):
    phi, theta, psi = angles
    rx = np.array([[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]])
    ry = np.array([[math.cos(theta), 0, math.sin(theta)], [0, 1, 0], [-math.sin(theta), 0, math.cos(theta)]])
    rz = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    r = rz @ ry @ rx
    np.testing.assert_allclose(quat_matrix(*conv.euler_to_quaternion(*angles)), r, atol=1e-14)
    np.testing.assert_allclose(np.array(conv.rotation_matrix(*angles)), r, atol=1e-14)
    np.testing.assert_allclose(r[:, 2], thrust_direction(angles), atol=1e-14)


def test_unwrap_picks_the_branch_nearest_the_previous_yaw():
    assert conv.unwrap(0.1, None) == 0.1
    assert conv.unwrap(-math.pi + 0.1, math.pi - 0.05) == pytest.approx(math.pi + 0.1)
    assert conv.unwrap(math.pi - 0.1, -math.pi + 0.05 - 4 * math.pi) == pytest.approx(-math.pi - 0.1 - 4 * math.pi)
    assert conv.unwrap(0.3, 0.2) == 0.3


@pytest.mark.parametrize("seed", range(20))
def test_body_rates_are_the_angular_velocity_of_r(seed):
    """p, q, r from Euler rates equal vee(R^T dR/dt) (finite differences of R(t))."""
    rng = np.random.default_rng(seed)
    angles = rng.uniform([-2, -1.3, -3], [2, 1.3, 3])
    rates = rng.uniform(-2, 2, 3)
    h = 1e-6
    r0 = np.array(conv.rotation_matrix(*(angles - h * rates)))
    r1 = np.array(conv.rotation_matrix(*(angles + h * rates)))
    omega_hat = np.array(conv.rotation_matrix(*angles)).T @ (r1 - r0) / (2 * h)
    expected = [omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]]
    assert conv.euler_rates_to_body(angles, rates) == pytest.approx(expected, abs=1e-7)
    assert conv.body_rates_to_euler(angles, conv.euler_rates_to_body(angles, rates)) == pytest.approx(rates,
                                                                                                   abs=1e-12)


# ----------------------------------------------------------------------------- stamps

@pytest.mark.parametrize("rate", [1000.0, 500.0, 300.0, 250.0, 333.0])
def test_stamp_round_trip(rate):
    period = conv.period_ns(rate)
    for k in (0, 1, 7, 999, 1000, 49_999, 50_000, 10**7):
        sec, nanosec = conv.stamp_from_step(k, period)
        assert 0 <= nanosec < 1_000_000_000
        stamp = Clock().clock
        stamp.sec, stamp.nanosec = sec, nanosec
        assert conv.step_from_stamp(stamp, period) == k


def test_stamp_between_steps_is_refused():
    stamp = Clock().clock
    stamp.sec, stamp.nanosec = 0, 1_500_000
    with pytest.raises(MessageError, match="bad_stamp"):
        conv.step_from_stamp(stamp, PERIOD)


# ----------------------------------------------------------------------------- messages

def test_pose_stamped_round_trip():
    pose = random_pose()
    msg = PoseStamped()
    conv.fill_pose_stamped(msg, 42, PERIOD, pose)
    assert msg.header.frame_id == WORLD_FRAME
    assert conv.step_from_stamp(msg.header.stamp, PERIOD) == 42
    assert conv.read_pose_stamped(msg) == pytest.approx(pose, abs=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_odometry_twist_is_body_frame_and_reads_back_to_world_velocity_and_euler_rates(seed):
    pose, velocity = random_pose(), random_vector(6)
    msg = Odometry()
    conv.fill_odometry(msg, 3, PERIOD, pose, velocity)
    assert (msg.header.frame_id, msg.child_frame_id) == (WORLD_FRAME, BODY_FRAME)
    r = np.array(conv.rotation_matrix(*pose[3:]))
    lin = msg.twist.twist.linear
    np.testing.assert_allclose([lin.x, lin.y, lin.z], r.T @ velocity[:3], atol=1e-12)
    ang = msg.twist.twist.angular
    assert [ang.x, ang.y, ang.z] == pytest.approx(conv.euler_rates_to_body(pose[3:], velocity[3:]), abs=1e-12)
    back_pose, back_velocity = conv.read_odometry(msg)
    assert back_pose == pytest.approx(pose, abs=1e-12)
    assert back_velocity == pytest.approx(velocity, abs=1e-11)


def test_accel_and_rotor_speeds_and_reference_round_trip():
    eta = random_vector(6)
    msg = AccelStamped()
    conv.fill_accel(msg, 5, PERIOD, eta)
    assert conv.read_accel(msg) == eta

    omega = random_vector(4, 900.0)
    js = JointState()
    conv.fill_rotor_speeds(js, 5, PERIOD, omega)
    assert list(js.name) == list(ROTOR_NAMES) and list(js.position) == [] and list(js.effort) == []
    assert conv.read_rotor_speeds(js) == omega

    ref, rate = random_pose(), random_vector(6)
    m = new_reference()
    conv.fill_reference(m, 5, PERIOD, ref, rate)
    assert list(m.joint_names) == [BODY_FRAME] and len(m.points) == 1 and list(m.points[0].accelerations) == []
    back_ref, back_rate = conv.read_reference(m)
    assert back_ref == pytest.approx(ref, abs=1e-12)
    assert back_rate == rate


def test_rotor_speeds_are_reordered_by_name():
    js = JointState()
    js.name = ["rotor_3", "rotor_1", "rotor_4", "rotor_2"]
    js.velocity = [3.0, 1.0, 4.0, 2.0]
    assert conv.read_rotor_speeds(js) == [1.0, 2.0, 3.0, 4.0]


# ----------------------------------------------------------------------------- bad messages

def _pose_with(**changes):
    msg = PoseStamped()
    conv.fill_pose_stamped(msg, 1, PERIOD, [0.0] * 6)
    for path, value in changes.items():
        obj = msg
        parts = path.split("__")
        for p in parts[:-1]:
            obj = getattr(obj, p)
        setattr(obj, parts[-1], value)
    return msg


@pytest.mark.parametrize("changes, reason", [
    ({"pose__position__x": float("nan")}, "non_finite"),
    ({"pose__position__z": float("inf")}, "non_finite"),
    ({"pose__orientation__w": float("nan")}, "non_finite"),
    ({"pose__orientation__w": 0.5}, "bad_quaternion"),
    ({"header__frame_id": "map"}, "bad_frame"),
])
def test_bad_pose_is_refused(changes, reason):
    msg = _pose_with(**changes)
    with pytest.raises(MessageError) as err:
        conv.read_pose_stamped(msg)
    assert err.value.reason == reason
    with pytest.raises(MessageError) as err:  # the raw path refuses the same, for the same reason
        conv.pose_stamped_from_bytes(serialize_message(msg), PERIOD)
    assert err.value.reason == reason


@pytest.mark.parametrize("names, velocity, reason", [
    (list(ROTOR_NAMES), [1.0, 2.0, 3.0], "bad_length"),
    (list(ROTOR_NAMES), [1.0, 2.0, 3.0, 4.0, 5.0], "bad_length"),
    (list(ROTOR_NAMES[:3]), [1.0, 2.0, 3.0, 4.0], "bad_length"),
    (["rotor_1", "rotor_2", "rotor_3", "rotor_5"], [1.0, 2.0, 3.0, 4.0], "bad_names"),
    (["rotor_1", "rotor_1", "rotor_3", "rotor_4"], [1.0, 2.0, 3.0, 4.0], "bad_names"),
    (["m1", "m2", "m3", "m4"], [1.0, 2.0, 3.0, 4.0], "bad_names"),
    (list(ROTOR_NAMES), [1.0, float("nan"), 3.0, 4.0], "non_finite"),
    (list(ROTOR_NAMES), [1.0, 2.0, float("-inf"), 4.0], "non_finite"),
])
def test_bad_rotor_speeds_are_refused(names, velocity, reason):
    js = JointState()
    js.name, js.velocity = names, velocity
    for read in (conv.read_rotor_speeds, lambda m: conv.rotor_speeds_from_bytes(serialize_message(m), PERIOD)):
        with pytest.raises(MessageError) as err:
            read(js)
        assert err.value.reason == reason


def test_bad_odometry_accel_reference_are_refused():
    odom = Odometry()
    conv.fill_odometry(odom, 1, PERIOD, [0.0] * 6, [0.0] * 6)
    odom.child_frame_id = "world"
    with pytest.raises(MessageError, match="bad_frame"):
        conv.read_odometry(odom)
    odom.child_frame_id = BODY_FRAME
    odom.twist.twist.angular.y = float("nan")
    with pytest.raises(MessageError, match="non_finite"):
        conv.odometry_from_bytes(serialize_message(odom), PERIOD)

    acc = AccelStamped()
    conv.fill_accel(acc, 1, PERIOD, [0.0] * 6)
    acc.accel.angular.z = float("inf")
    with pytest.raises(MessageError, match="non_finite"):
        conv.read_accel(acc)

    ref = new_reference()
    conv.fill_reference(ref, 1, PERIOD, [0.0] * 6, [0.0] * 6)
    ref.joint_names = ["rotor_1"]
    with pytest.raises(MessageError, match="bad_names"):
        conv.reference_from_bytes(serialize_message(ref), PERIOD)
    ref.joint_names = [BODY_FRAME]
    ref.points = []
    with pytest.raises(MessageError, match="bad_length"):
        conv.read_reference(ref)


def test_truncated_or_big_endian_bytes_are_malformed():
    data = conv.odometry_bytes(1, PERIOD, [0.0] * 6, [0.0] * 6)
    with pytest.raises(MessageError, match="malformed"):
        conv.odometry_from_bytes(data[:200], PERIOD)
    with pytest.raises(MessageError, match="malformed"):
        conv.pose_stamped_from_bytes(b"\x00\x00\x00\x00" + data[4:84], PERIOD)


# ----------------------------------------------------------------------------- raw CDR path

_PRIMITIVE_SIZE = {"bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2, "int32": 4,
                   "uint32": 4, "float32": 4, "int64": 8, "uint64": 8, "float64": 8}


def _padding(data: bytes, msgtype: str) -> set[int]:
    """Byte offsets of the alignment padding in a little-endian XCDR1 message of ``msgtype``.

    Walks the type's fields (rosbags' Jazzy typestore: an independent description of the layout)
    with CDR alignment relative to the end of the 4-byte encapsulation header, reading sequence and
    string lengths from ``data``. rmw leaves padding bytes uninitialised, so they differ run to run.
    """
    import struct

    from rosbags.interfaces import Nodetype
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    pad: set[int] = set()
    pos = [0]  # offset after the encapsulation header

    def align(n: int) -> None:
        gap = -pos[0] % n
        pad.update(range(4 + pos[0], 4 + pos[0] + gap))
        pos[0] += gap

    def u32() -> int:
        align(4)
        (v,) = struct.unpack_from("<I", data, 4 + pos[0])
        pos[0] += 4
        return v

    def walk(node) -> None:
        kind, desc = node
        if kind == Nodetype.NAME:
            for _name, sub in ts.fielddefs[desc][1]:
                walk(sub)
        elif kind == Nodetype.BASE:
            typename = desc[0]
            if typename == "string":
                length = u32()  # includes the terminating NUL
                pos[0] += length
            else:
                align(_PRIMITIVE_SIZE[typename])
                pos[0] += _PRIMITIVE_SIZE[typename]
        elif kind == Nodetype.ARRAY:
            for _ in range(desc[1]):
                walk(desc[0])
        elif kind == Nodetype.SEQUENCE:
            for _ in range(u32()):
                walk(desc[0])
        else:  # pragma: no cover
            raise AssertionError(kind)

    walk((Nodetype.NAME, msgtype))
    # the walk covered the message, but for a few trailing bytes rmw may add (seen: 4 after JointState)
    assert 0 <= len(data) - (4 + pos[0]) < 8, (msgtype, 4 + pos[0], len(data))
    pad.update(range(4 + pos[0], len(data)))
    return pad


def _masked(data: bytes, pad: set[int]) -> bytes:
    return bytes(0 if i in pad else b for i, b in enumerate(data))


def test_raw_bytes_equal_what_rclpy_serialises():
    """Our encoder's bytes equal rclpy's byte for byte, alignment padding masked (rmw leaves it
    uninitialised; ours is zero); they deserialise to the fill_* message; rmw's bytes decode like read_*."""
    pose, vel, eta, omega = random_pose(), random_vector(6), random_vector(6), random_vector(4, 800.0)
    ref, rate = random_pose(), random_vector(6)
    k = 123_456
    cases = [
        (PoseStamped, conv.fill_pose_stamped, (pose,), conv.pose_stamped_bytes, conv.pose_stamped_from_bytes,
         conv.read_pose_stamped),
        (Odometry, conv.fill_odometry, (pose, vel), conv.odometry_bytes, conv.odometry_from_bytes,
         conv.read_odometry),
        (AccelStamped, conv.fill_accel, (eta,), conv.accel_bytes, conv.accel_from_bytes, conv.read_accel),
        (JointState, conv.fill_rotor_speeds, (omega,), conv.rotor_speeds_bytes, conv.rotor_speeds_from_bytes,
         conv.read_rotor_speeds),
        (MultiDOFJointTrajectory, conv.fill_reference, (ref, rate), conv.reference_bytes,
         conv.reference_from_bytes, conv.read_reference),
    ]
    for cls, fill, args, encode, decode, read in cases:
        msg = new_reference() if cls is MultiDOFJointTrajectory else cls()
        fill(msg, k, PERIOD, *args)
        ours = encode(k, PERIOD, *args)
        theirs = serialize_message(msg)
        assert len(ours) == len(theirs), cls.__name__
        msgtype = f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
        pad = _padding(theirs, msgtype)
        assert _padding(ours, msgtype) == pad, cls.__name__
        assert _masked(ours, pad) == _masked(theirs, pad), cls.__name__
        assert not any(ours[i] for i in pad), cls.__name__  # our padding is zero
        assert deserialize_message(ours, cls) == msg, cls.__name__
        expected = read(msg)
        expected = expected if isinstance(expected, tuple) else (expected,)
        for data in (ours, theirs):  # fast path (our bytes) and general decoder (rmw's padding)
            got = decode(data, PERIOD)
            assert got[0] == k
            for a, b in zip(got[1:], expected):
                assert a == pytest.approx(b, abs=1e-12), cls.__name__
    clock = deserialize_message(conv.clock_bytes(k, PERIOD), Clock)
    assert (clock.clock.sec, clock.clock.nanosec) == conv.stamp_from_step(k, PERIOD)
    assert conv.step_from_bytes(conv.clock_bytes(k, PERIOD), PERIOD) == k


def test_general_decoder_reads_other_frames_and_names():
    msg = PoseStamped()
    conv.fill_pose_stamped(msg, 2, PERIOD, [1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    msg.header.frame_id = "a_much_longer_frame_name"
    sec, nanosec, frame, values = cdr.decode_pose_stamped(serialize_message(msg))
    assert (sec, nanosec, frame) == (0, 2_000_000, "a_much_longer_frame_name")
    assert values[:3] == (1.0, 2.0, 3.0)
    js = JointState()
    js.name = ["rotor_4", "rotor_3", "rotor_2", "rotor_1"]
    js.position = [0.5, 0.5, 0.5, 0.5]
    js.velocity = [4.0, 3.0, 2.0, 1.0]
    js.effort = [9.0, 9.0, 9.0, 9.0]
    assert conv.rotor_speeds_from_bytes(serialize_message(js), PERIOD) == (0, [1.0, 2.0, 3.0, 4.0])


def test_fast_path_is_only_taken_for_the_exact_layout():
    """A reference with an acceleration has other sizes: the general decoder reads it, correctly."""
    ref, rate = random_pose(), random_vector(6)
    msg = new_reference()
    conv.fill_reference(msg, 9, PERIOD, ref, rate)
    msg.points[0].accelerations = [Twist()]
    data = serialize_message(msg)
    assert cdr.reference_template(WORLD_FRAME, BODY_FRAME).decode_fast(data) is None
    k, got_ref, got_rate = conv.reference_from_bytes(data, PERIOD)
    assert k == 9 and got_ref == pytest.approx(ref, abs=1e-12) and got_rate == rate
    ours = conv.reference_bytes(9, PERIOD, ref, rate)
    assert cdr.reference_template(WORLD_FRAME, BODY_FRAME).decode_fast(ours) is not None
