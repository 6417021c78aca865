"""The codec table (ros/codec.py): conventions, round trips, validation, the wire bytes (no DDS)."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from quad_gpebo_control.errors import MessageError
from quad_gpebo_control import frames  # the convention the codec uses
from quad_gpebo_control.frames import thrust_direction
from quad_gpebo_control.ros import codec, topics
from quad_gpebo_control.ros.topics import BODY_FRAME, ROTOR_NAMES, WORLD_FRAME

geometry_msgs = pytest.importorskip("geometry_msgs.msg")
from geometry_msgs.msg import AccelStamped, PoseStamped, Transform, Twist, WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint  # noqa: E402

PERIOD = codec.period_ns(1000.0)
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


CLASSES = {codec.POSE: PoseStamped, codec.ODOMETRY: Odometry, codec.DISTURBANCE: AccelStamped,
           codec.ROTOR_SPEEDS: JointState, codec.REFERENCE: MultiDOFJointTrajectory, codec.WRENCH: WrenchStamped,
           codec.CLOCK: Clock}


def message(entry, k, *values):
    """The rclpy message of what ``entry.encode`` publishes (our bytes, deserialised by rclpy)."""
    return deserialize_message(entry.encode(k, PERIOD, *values), CLASSES[entry])


def decode(entry, msg, period=PERIOD):
    """``entry.decode`` of an rclpy message (serialised by rclpy: its padding, the general decoder)."""
    return entry.decode(serialize_message(msg), period)


# ----------------------------------------------------------------------------- attitude

@pytest.mark.parametrize("angles", random_angles())
def test_euler_quaternion_round_trip(angles):
    q = frames.euler_to_quaternion(*angles)
    assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-14)
    back = frames.quaternion_to_euler(*q)
    assert back == pytest.approx(angles, abs=1e-12)


@pytest.mark.parametrize("angles", random_angles(50))
def test_quaternion_is_rz_ry_rx_and_its_third_column_is_the_thrust_direction(angles):
    phi, theta, psi = angles
    rx = np.array([[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]])
    ry = np.array([[math.cos(theta), 0, math.sin(theta)], [0, 1, 0], [-math.sin(theta), 0, math.cos(theta)]])
    rz = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    r = rz @ ry @ rx
    np.testing.assert_allclose(quat_matrix(*frames.euler_to_quaternion(*angles)), r, atol=1e-14)
    np.testing.assert_allclose(np.array(frames.rotation_matrix(*angles)), r, atol=1e-14)
    np.testing.assert_allclose(r[:, 2], thrust_direction(angles), atol=1e-14)


def test_unwrap_picks_the_branch_nearest_the_previous_yaw():
    assert frames.unwrap(0.1, None) == 0.1
    assert frames.unwrap(-math.pi + 0.1, math.pi - 0.05) == pytest.approx(math.pi + 0.1)
    assert frames.unwrap(math.pi - 0.1, -math.pi + 0.05 - 4 * math.pi) == pytest.approx(-math.pi - 0.1 - 4 * math.pi)
    assert frames.unwrap(0.3, 0.2) == 0.3


@pytest.mark.parametrize("seed", range(20))
def test_body_rates_are_the_angular_velocity_of_r(seed):
    """p, q, r from Euler rates equal vee(R^T dR/dt) (finite differences of R(t))."""
    rng = np.random.default_rng(seed)
    angles = rng.uniform([-2, -1.3, -3], [2, 1.3, 3])
    rates = rng.uniform(-2, 2, 3)
    h = 1e-6
    r0 = np.array(frames.rotation_matrix(*(angles - h * rates)))
    r1 = np.array(frames.rotation_matrix(*(angles + h * rates)))
    omega_hat = np.array(frames.rotation_matrix(*angles)).T @ (r1 - r0) / (2 * h)
    expected = [omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]]
    assert frames.euler_rates_to_body(angles, rates) == pytest.approx(expected, abs=1e-7)
    assert frames.body_rates_to_euler(angles, frames.euler_rates_to_body(angles, rates)) == pytest.approx(rates,
                                                                                                   abs=1e-12)


# ----------------------------------------------------------------------------- the table

def test_every_topic_with_numbers_has_one_codec_of_its_type():
    assert set(codec.CODECS) == set(topics.ALL_TOPICS) - {topics.DIAGNOSTICS}
    for topic, entry in codec.CODECS.items():
        assert entry.type == topic.type and topic in entry.topics
    assert set(codec.BY_TYPE) == {t.type for t in codec.CODECS}


# ----------------------------------------------------------------------------- stamps

@pytest.mark.parametrize("rate", [1000.0, 500.0, 300.0, 250.0, 333.0])
def test_stamp_round_trip(rate):
    period = codec.period_ns(rate)
    for k in (0, 1, 7, 999, 1000, 49_999, 50_000, 10**7):
        sec, nanosec = codec.stamp_from_step(k, period)
        assert 0 <= nanosec < 1_000_000_000
        clock = deserialize_message(codec.CLOCK.encode(k, period), Clock)
        assert (clock.clock.sec, clock.clock.nanosec) == (sec, nanosec)
        assert codec.CLOCK.decode(codec.CLOCK.encode(k, period), period) == (k,)
        assert codec.step(codec.POSE.encode(k, period, [0.0] * 6), period) == k


def test_stamp_between_steps_is_refused():
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = 0, 1_500_000
    for read in (lambda d: codec.step(d, PERIOD), lambda d: codec.CLOCK.decode(d, PERIOD)):
        with pytest.raises(MessageError, match="bad_stamp"):
            read(serialize_message(clock))
    assert codec.CLOCK.decode(serialize_message(clock), 1) == (1_500_000,)  # period 1: the stamp in ns


# ----------------------------------------------------------------------------- messages

def test_pose_stamped_round_trip():
    pose = random_pose()
    msg = message(codec.POSE, 42, pose)
    assert msg.header.frame_id == WORLD_FRAME
    k, back = decode(codec.POSE, msg)
    assert k == 42
    assert back == pytest.approx(pose, abs=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_odometry_twist_is_body_frame_and_reads_back_to_world_velocity_and_euler_rates(seed):
    pose, velocity = random_pose(), random_vector(6)
    msg = message(codec.ODOMETRY, 3, pose, velocity)
    assert (msg.header.frame_id, msg.child_frame_id) == (WORLD_FRAME, BODY_FRAME)
    r = np.array(frames.rotation_matrix(*pose[3:]))
    lin = msg.twist.twist.linear
    np.testing.assert_allclose([lin.x, lin.y, lin.z], r.T @ velocity[:3], atol=1e-12)
    ang = msg.twist.twist.angular
    assert [ang.x, ang.y, ang.z] == pytest.approx(frames.euler_rates_to_body(pose[3:], velocity[3:]), abs=1e-12)
    assert list(msg.pose.covariance) == [0.0] * 36 and list(msg.twist.covariance) == [0.0] * 36
    k, back_pose, back_velocity = decode(codec.ODOMETRY, msg)
    assert k == 3
    assert back_pose == pytest.approx(pose, abs=1e-12)
    assert back_velocity == pytest.approx(velocity, abs=1e-11)


def test_accel_and_rotor_speeds_and_reference_round_trip():
    eta = random_vector(6)
    assert decode(codec.DISTURBANCE, message(codec.DISTURBANCE, 5, eta)) == (5, eta)

    omega = random_vector(4, 900.0)
    js = message(codec.ROTOR_SPEEDS, 5, omega)
    assert list(js.name) == list(ROTOR_NAMES) and list(js.position) == [] and list(js.effort) == []
    assert decode(codec.ROTOR_SPEEDS, js) == (5, omega)

    ref, rate = random_pose(), random_vector(6)
    m = message(codec.REFERENCE, 5, ref, rate)
    assert list(m.joint_names) == [BODY_FRAME] and len(m.points) == 1 and list(m.points[0].accelerations) == []
    k, back_ref, back_rate = decode(codec.REFERENCE, m)
    assert k == 5
    assert back_ref == pytest.approx(ref, abs=1e-12)
    assert back_rate == rate


def test_rotor_speeds_are_reordered_by_name():
    js = JointState()
    js.name = ["rotor_3", "rotor_1", "rotor_4", "rotor_2"]
    js.velocity = [3.0, 1.0, 4.0, 2.0]
    assert decode(codec.ROTOR_SPEEDS, js) == (0, [1.0, 2.0, 3.0, 4.0])


# ----------------------------------------------------------------------------- bad messages

def _pose_with(**changes):
    msg = message(codec.POSE, 1, [0.0] * 6)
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
    ({"header__stamp__nanosec": 1_500_000}, "bad_stamp"),
])
def test_bad_pose_is_refused(changes, reason):
    msg = _pose_with(**changes)
    with pytest.raises(MessageError) as err:  # rclpy's bytes: the general decoder
        decode(codec.POSE, msg)
    assert err.value.reason == reason
    ours = codec.POSE.template.encode(msg.header.stamp.sec, msg.header.stamp.nanosec, (
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z, msg.pose.orientation.x,
        msg.pose.orientation.y, msg.pose.orientation.z, msg.pose.orientation.w))
    if reason != "bad_frame":  # the template's fast path refuses the same, for the same reason
        assert codec.POSE.template.decode_fast(ours) is not None
        with pytest.raises(MessageError) as err:
            codec.POSE.decode(ours, PERIOD)
        assert err.value.reason == reason


def test_the_first_fault_in_check_order_is_the_reason():
    """Structure (frames, names, sizes), then the stamp, then the values, on both paths."""
    msg = _pose_with(header__frame_id="map", header__stamp__nanosec=1, pose__position__x=float("nan"))
    with pytest.raises(MessageError, match="bad_frame"):
        decode(codec.POSE, msg)
    msg.header.frame_id = WORLD_FRAME
    with pytest.raises(MessageError, match="bad_stamp"):
        decode(codec.POSE, msg)
    bad_twist = codec.ODOMETRY.template.encode(0, 1, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), (float("nan"),) * 6)
    with pytest.raises(MessageError, match="bad_stamp"):  # the fast path: the stamp before the values
        codec.ODOMETRY.decode(bad_twist, PERIOD)
    js = JointState()
    js.name, js.velocity = ["m1", "m2", "m3", "m4"], [1.0, float("nan"), 3.0, 4.0]
    with pytest.raises(MessageError, match="non_finite"):  # rotor names are values (they may be reordered)
        decode(codec.ROTOR_SPEEDS, js)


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
    with pytest.raises(MessageError) as err:
        decode(codec.ROTOR_SPEEDS, js)
    assert err.value.reason == reason


def test_bad_odometry_accel_reference_are_refused():
    odom = message(codec.ODOMETRY, 1, [0.0] * 6, [0.0] * 6)
    odom.child_frame_id = "world"
    with pytest.raises(MessageError, match="bad_frame"):
        decode(codec.ODOMETRY, odom)
    odom.child_frame_id = BODY_FRAME
    odom.twist.twist.angular.y = float("nan")
    with pytest.raises(MessageError, match="non_finite"):
        decode(codec.ODOMETRY, odom)

    acc = message(codec.DISTURBANCE, 1, [0.0] * 6)
    acc.accel.angular.z = float("inf")
    with pytest.raises(MessageError, match="non_finite"):
        decode(codec.DISTURBANCE, acc)

    ref = message(codec.REFERENCE, 1, [0.0] * 6, [0.0] * 6)
    ref.joint_names = ["rotor_1"]
    with pytest.raises(MessageError, match="bad_names"):
        decode(codec.REFERENCE, ref)
    ref.joint_names = [BODY_FRAME]
    ref.points = []
    with pytest.raises(MessageError, match="bad_length"):
        decode(codec.REFERENCE, ref)
    ref = message(codec.REFERENCE, 1, [0.0] * 6, [0.0] * 6)
    ref.points[0].velocities = []
    with pytest.raises(MessageError, match=r"bad_length: points\[0\].velocities has 0 elements, expected 1"):
        decode(codec.REFERENCE, ref)


def test_truncated_or_big_endian_bytes_are_malformed():
    data = codec.ODOMETRY.encode(1, PERIOD, [0.0] * 6, [0.0] * 6)
    with pytest.raises(MessageError, match="malformed"):
        codec.ODOMETRY.decode(data[:200], PERIOD)
    with pytest.raises(MessageError, match="malformed"):
        codec.POSE.decode(b"\x00\x00\x00\x00" + data[4:84], PERIOD)


def test_stamp_reader_reads_every_contract_type_and_others_by_their_first_field():
    """The recorder's time line: the table's types, and any type whose first field is a Header or a Time."""
    from quad_gpebo_control.bag.writer import jazzy_typestore

    store = jazzy_typestore()
    k = 123_456
    for entry in codec.BY_TYPE.values():
        args = {codec.POSE: ([0.0] * 6,), codec.ODOMETRY: ([0.0] * 6, [0.0] * 6), codec.DISTURBANCE: ([0.0] * 6,),
                codec.ROTOR_SPEEDS: ([0.0] * 4,), codec.REFERENCE: ([0.0] * 6, [0.0] * 6), codec.WRENCH: ([0.0] * 4,),
                codec.CLOCK: ()}[entry]
        assert codec.stamp_reader(entry.type)(entry.encode(k, PERIOD, *args)) == k * PERIOD, entry.type
    path = store.types["nav_msgs/msg/Path"](header=store.types["std_msgs/msg/Header"](
        stamp=store.types["builtin_interfaces/msg/Time"](sec=3, nanosec=7), frame_id="world"), poses=[])
    for little in (True, False):
        data = store.serialize_cdr(path, "nav_msgs/msg/Path") if little else store.serialize_cdr(
            path, "nav_msgs/msg/Path", little_endian=False)
        assert codec.stamp_reader("nav_msgs/msg/Path", store)(bytes(data)) == 3_000_000_007
    assert codec.stamp_reader("nav_msgs/msg/Path") is None  # no typestore: only the table's types
    assert codec.stamp_reader("std_msgs/msg/String", store) is None
    assert codec.stamp_reader("nope_msgs/msg/Nope", store) is None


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


def _by_hand(entry, k, *values):
    """The rclpy message the contract describes, built field by field (independently of the table)."""
    sec, nanosec = divmod(k * PERIOD, 1_000_000_000)
    msg = CLASSES[entry]()
    if entry is codec.CLOCK:
        msg.clock.sec, msg.clock.nanosec = sec, nanosec
        return msg
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id = {codec.ROTOR_SPEEDS: "", codec.WRENCH: BODY_FRAME}.get(entry, WORLD_FRAME)

    def pose_into(point, quat, pose):
        point.x, point.y, point.z = pose[:3]
        quat.x, quat.y, quat.z, quat.w = frames.euler_to_quaternion(*pose[3:])

    def vec6_into(twist, v):
        twist.linear.x, twist.linear.y, twist.linear.z = v[:3]
        twist.angular.x, twist.angular.y, twist.angular.z = v[3:]

    if entry is codec.POSE:
        pose_into(msg.pose.position, msg.pose.orientation, values[0])
    elif entry is codec.ODOMETRY:
        pose, velocity = values
        msg.child_frame_id = BODY_FRAME
        pose_into(msg.pose.pose.position, msg.pose.pose.orientation, pose)
        vec6_into(msg.twist.twist, frames.body_twist(pose[3:], velocity))  # checked against R^T v above
    elif entry is codec.DISTURBANCE:
        vec6_into(msg.accel, values[0])
    elif entry is codec.ROTOR_SPEEDS:
        msg.name, msg.velocity = list(ROTOR_NAMES), list(values[0])
    elif entry is codec.WRENCH:  # U1 is the force along body z; U2..U4 the torques about body x, y, z
        msg.wrench.force.z = values[0][0]
        msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = values[0][1:]
    else:
        point, transform, twist = MultiDOFJointTrajectoryPoint(), Transform(), Twist()
        pose_into(transform.translation, transform.rotation, values[0])
        vec6_into(twist, values[1])
        point.transforms, point.velocities = [transform], [twist]
        msg.joint_names, msg.points = [BODY_FRAME], [point]
    return msg


def test_raw_bytes_equal_what_rclpy_serialises():
    """Our encoder's bytes equal rclpy's of the message built by hand, byte for byte with the alignment
    padding masked (rmw leaves it uninitialised; ours is zero), and deserialise to a message equal to it;
    rmw's bytes decode (general decoder) as ours (fast path) do."""
    pose, vel, eta, omega = random_pose(), random_vector(6), random_vector(6), random_vector(4, 800.0)
    ref, rate = random_pose(), random_vector(6)
    k = 123_456
    cases = [(codec.POSE, (pose,)), (codec.ODOMETRY, (pose, vel)), (codec.DISTURBANCE, (eta,)),
             (codec.ROTOR_SPEEDS, (omega,)), (codec.REFERENCE, (ref, rate)), (codec.WRENCH, (random_vector(4),)),
             (codec.CLOCK, ())]
    for entry, args in cases:
        name = entry.type
        msg = _by_hand(entry, k, *args)
        ours = entry.encode(k, PERIOD, *args)
        theirs = serialize_message(msg)
        assert len(ours) == len(theirs), name
        pad = _padding(theirs, name)
        assert _padding(ours, name) == pad, name
        back = deserialize_message(ours, CLASSES[entry])
        assert back == msg, name
        assert _masked(ours, pad) == _masked(theirs, pad), name
        assert not any(ours[i] for i in pad), name  # our padding is zero
        assert entry.template.decode_fast(ours) is not None, name
        assert entry.decode(theirs, PERIOD) == entry.decode(ours, PERIOD), name
        assert entry.decode(ours, PERIOD)[0] == k, name


def test_general_decoder_reads_other_frames_and_names():
    msg = message(codec.POSE, 2, [1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    msg.header.frame_id = "a_much_longer_frame_name"
    fields = codec.cdr.decode(codec.POSE.layout, serialize_message(msg))
    assert (fields["header.stamp"], fields["header.frame_id"]) == ((0, 2_000_000), "a_much_longer_frame_name")
    assert fields["pose"][:3] == (1.0, 2.0, 3.0)
    js = JointState()
    js.header.frame_id = "any frame"
    js.name = ["rotor_4", "rotor_3", "rotor_2", "rotor_1"]
    js.position = [0.5, 0.5, 0.5, 0.5]
    js.velocity = [4.0, 3.0, 2.0, 1.0]
    js.effort = [9.0, 9.0, 9.0, 9.0]
    assert decode(codec.ROTOR_SPEEDS, js) == (0, [1.0, 2.0, 3.0, 4.0])


def test_fast_path_is_only_taken_for_the_exact_layout():
    """A reference with an acceleration has other sizes: the general decoder reads it, correctly."""
    ref, rate = random_pose(), random_vector(6)
    msg = message(codec.REFERENCE, 9, ref, rate)
    msg.points[0].accelerations = [Twist()]
    data = serialize_message(msg)
    assert codec.REFERENCE.template.decode_fast(data) is None
    k, got_ref, got_rate = codec.REFERENCE.decode(data, PERIOD)
    assert k == 9 and got_ref == pytest.approx(ref, abs=1e-12) and got_rate == rate
    ours = codec.REFERENCE.encode(9, PERIOD, ref, rate)
    assert codec.REFERENCE.template.decode_fast(ours) is not None
