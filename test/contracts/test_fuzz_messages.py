"""Fuzzing the codec table (:mod:`quad_gpebo_control.ros.codec`): anything either decodes to finite
values or raises MessageError.

No DDS. Two ways in, as the nodes and the bag tools see messages:

* messages of any shape, serialised by rclpy (what another ROS 2 program publishes; the general
  decoder): trees with random floats (NaN, +-inf, huge, subnormal), unit and non-unit quaternions,
  frames, stamps, wrong sequence lengths, wrong, missing or repeated rotor names, arrays as lists,
  tuples or numpy arrays, built as ``types.SimpleNamespace`` and copied into rclpy messages;
* raw CDR bytes (``decode``, the nodes' hot path, and :func:`quad_gpebo_control.ros.cdr.decode`
  of each layout): random bytes, random bytes behind a valid encapsulation header, and valid
  messages of every layout (fast-path templates and other frames / names, which take the general
  decoder) truncated, extended or with random bytes overwritten.

Injected: the above. Must happen: a converter returns values that are all finite (floats) of
the documented shape, or raises MessageError with one of the documented ``reason`` keys.
Must not happen: any other exception (IndexError, struct.error, OverflowError, ...), or a
non-finite value handed to the core.
"""

from __future__ import annotations

import math
from types import SimpleNamespace as NS

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from quad_gpebo_control.errors import MessageError
from quad_gpebo_control.frames import euler_to_quaternion
from quad_gpebo_control.ros import cdr, codec
from quad_gpebo_control.ros.topics import BODY_FRAME, ROTOR_NAMES, WORLD_FRAME

FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
PERIOD = codec.period_ns(1000.0)
REASONS = {"non_finite", "bad_length", "bad_names", "bad_frame", "bad_stamp", "bad_quaternion", "malformed"}

# ----------------------------------------------------------------------------- strategies

any_float = st.floats(allow_nan=True, allow_infinity=True)
plain = st.floats(-10.0, 10.0)
huge = st.sampled_from([1e308, -1e308, 1.7976931348623157e308, 1e200, -1e154, 5e-324, 0.0, -0.0])
floats = plain | any_float | huge
frames = st.sampled_from([WORLD_FRAME, BODY_FRAME, "", "map", "world ", "WORLD"])


def frame(expected):
    """Mostly the expected frame (so the values are reached), sometimes another one."""
    return st.sampled_from([expected] * 3) | frames

steps = st.integers(0, 10**6)
stamps = (steps.map(lambda k: divmod(k * PERIOD, 1_000_000_000))
          | st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1)))


@st.composite
def quaternions(draw):
    """Mostly unit quaternions (so that the twist conversion is reached), some near-unit, some junk."""
    kind = draw(st.sampled_from(["unit", "unit", "pitch90", "near", "junk"]))
    if kind == "junk":
        return draw(st.tuples(floats, floats, floats, floats))
    if kind == "pitch90":  # theta = +-90 deg: cos(theta) ~ 0 in the Euler-rate conversion
        s = draw(st.sampled_from([1.0, -1.0])) * math.sqrt(0.5)
        return (0.0, s, 0.0, math.sqrt(0.5))
    v = draw(st.tuples(plain, plain, plain, plain).filter(lambda q: sum(a * a for a in q) > 1e-6))
    n = math.sqrt(sum(a * a for a in v))
    scale = 1.0 + (draw(st.floats(-2e-3, 2e-3)) if kind == "near" else 0.0)
    return tuple(a / n * scale for a in v)


def vec3(values=floats):
    return st.tuples(values, values, values).map(lambda v: NS(x=v[0], y=v[1], z=v[2]))


def quat_ns():
    return quaternions().map(lambda q: NS(x=q[0], y=q[1], z=q[2], w=q[3]))


def headers(expected=WORLD_FRAME):
    return st.tuples(stamps, frame(expected)).map(lambda t: NS(stamp=NS(sec=t[0][0], nanosec=t[0][1]), frame_id=t[1]))


def poses():
    return st.builds(lambda p, q: NS(position=p, orientation=q), vec3(), quat_ns())


def twists():
    return st.builds(lambda lin, ang: NS(linear=lin, angular=ang), vec3(), vec3())


def float_arrays(min_size=0, max_size=6):
    lists = st.lists(floats, min_size=min_size, max_size=max_size)
    return lists | lists.map(tuple) | lists.map(lambda v: np.array(v, dtype=float))


rotor_name_lists = (st.permutations(list(ROTOR_NAMES))
                    | st.lists(st.sampled_from(list(ROTOR_NAMES) + ["rotor_5", "rotor_0", "", "ROTOR_1", "m1"]),
                               max_size=6))


def pose_stamped_msgs():
    return st.builds(lambda h, p: NS(header=h, pose=p), headers(), poses())


def odometry_msgs():
    return st.builds(lambda h, child, p, t: NS(header=h, child_frame_id=child, pose=NS(pose=p), twist=NS(twist=t)),
                     headers(), frame(BODY_FRAME), poses(), twists())


def accel_msgs():
    return st.builds(lambda h, a: NS(header=h, accel=a), headers(), twists())


def joint_state_msgs():
    return st.builds(lambda h, names, pos, vel, eff: NS(header=h, name=names, position=pos, velocity=vel, effort=eff),
                     headers(""), rotor_name_lists, float_arrays(0, 2), float_arrays(0, 6), float_arrays(0, 2))


def transforms():
    return st.builds(lambda t, q: NS(translation=t, rotation=q), vec3(), quat_ns())


def points():
    return st.builds(lambda tf, vel, acc: NS(transforms=tf, velocities=vel, accelerations=acc),
                     st.lists(transforms(), max_size=2), st.lists(twists(), max_size=2), st.lists(twists(), max_size=1))


def reference_msgs():
    names = st.sampled_from([[BODY_FRAME], [], [BODY_FRAME, BODY_FRAME], ["rotor_1"], [WORLD_FRAME]])
    return st.builds(lambda h, n, p: NS(header=h, joint_names=n, points=p), headers(), names,
                     st.lists(points(), min_size=0, max_size=2))


# ----------------------------------------------------------------------------- the property

def _numbers(value):
    """Every number in a (nested) result."""
    if isinstance(value, (list, tuple)):
        for v in value:
            yield from _numbers(v)
    else:
        yield value


def finite_or_message_error(call, shape=None):
    """``call()``: its floats are all finite (and nested lengths match ``shape``), or MessageError."""
    try:
        out = call()
    except MessageError as err:
        assert err.reason in REASONS, f"undocumented reason {err.reason!r}: {err}"
        return None
    for v in _numbers(out):
        assert isinstance(v, (int, float)) and not isinstance(v, bool), f"{type(v).__name__} in {out!r}"
        assert math.isfinite(v), f"non-finite value accepted: {out!r}"
    if shape is not None:
        assert _shape(out) == shape, f"{out!r} is not of shape {shape}"
    return out


def _shape(value):
    if isinstance(value, (list, tuple)):
        return tuple(_shape(v) for v in value) if any(isinstance(v, (list, tuple)) for v in value) else len(value)
    return None


# ----------------------------------------------------------------------------- messages of any shape

_ELEMENT = {"points": "MultiDOFJointTrajectoryPoint", "transforms": "Transform", "velocities": "Twist",
            "accelerations": "Twist"}


def _fill(msg, tree):
    """Copy a SimpleNamespace tree into the rclpy message ``msg`` (lists of trees become messages)."""
    from geometry_msgs.msg import Transform, Twist
    from trajectory_msgs.msg import MultiDOFJointTrajectoryPoint

    classes = {"MultiDOFJointTrajectoryPoint": MultiDOFJointTrajectoryPoint, "Transform": Transform, "Twist": Twist}
    for name, value in vars(tree).items():
        if isinstance(value, NS):
            _fill(getattr(msg, name), value)
        elif name in _ELEMENT:
            items = []
            for v in value:
                item = classes[_ELEMENT[name]]()
                _fill(item, v)
                items.append(item)
            setattr(msg, name, items)
        elif isinstance(value, (list, tuple, np.ndarray)) and name != "name" and name != "joint_names":
            setattr(msg, name, [float(v) for v in value])
        else:
            setattr(msg, name, value)
    return msg


def _bytes(tree, msgtype: str) -> bytes:
    """rclpy's CDR bytes of the message ``tree`` describes."""
    import importlib

    from rclpy.serialization import serialize_message

    pkg, _, name = msgtype.split("/")
    return serialize_message(_fill(getattr(importlib.import_module(f"{pkg}.msg"), name)(), tree))


def _decoded(entry, tree):
    return entry.decode(_bytes(tree, entry.type), PERIOD)


@FUZZ
@given(msg=pose_stamped_msgs())
def test_any_pose_stamped_is_finite_or_message_error(msg):
    finite_or_message_error(lambda: _decoded(codec.POSE, msg)[1], 6)
    data = _bytes(msg, codec.POSE.type)
    finite_or_message_error(lambda: codec.step(data, PERIOD))


@FUZZ
@given(msg=odometry_msgs())
@example(msg=NS(header=NS(stamp=NS(sec=0, nanosec=0), frame_id=WORLD_FRAME), child_frame_id=BODY_FRAME,
                pose=NS(pose=NS(position=NS(x=0.0, y=0.0, z=0.0),
                                orientation=NS(x=0.0, y=math.sqrt(0.5), z=0.0, w=math.sqrt(0.5)))),
                twist=NS(twist=NS(linear=NS(x=0.0, y=0.0, z=0.0), angular=NS(x=0.0, y=0.0, z=1e300)))))
def test_any_odometry_is_finite_or_message_error(msg):
    finite_or_message_error(lambda: _decoded(codec.ODOMETRY, msg)[1:], (6, 6))


@FUZZ
@given(msg=accel_msgs())
def test_any_accel_is_finite_or_message_error(msg):
    finite_or_message_error(lambda: _decoded(codec.DISTURBANCE, msg)[1], 6)


@FUZZ
@given(msg=joint_state_msgs())
def test_any_rotor_speeds_is_finite_or_message_error(msg):
    out = finite_or_message_error(lambda: _decoded(codec.ROTOR_SPEEDS, msg)[1], 4)
    if out is not None:  # accepted: exactly the four rotors, reordered by name
        assert sorted(msg.name) == sorted(ROTOR_NAMES) and len(msg.velocity) == 4
        assert out == [float(msg.velocity[list(msg.name).index(n)]) for n in ROTOR_NAMES]


@FUZZ
@given(msg=reference_msgs())
def test_any_reference_is_finite_or_message_error(msg):
    finite_or_message_error(lambda: _decoded(codec.REFERENCE, msg)[1:], (6, 6))


# ----------------------------------------------------------------------------- raw CDR bytes

def _valid_messages():
    """Valid CDR of every loop type: the fast-path layouts and others (general decoder)."""
    name_lists = st.permutations(list(ROTOR_NAMES)) | st.lists(
        st.sampled_from(list(ROTOR_NAMES) + ["rotor_5", ""]), max_size=5)
    f7, f6 = st.lists(floats, min_size=7, max_size=7), st.lists(floats, min_size=6, max_size=6)
    sec_ns = stamps
    world = frame(WORLD_FRAME)
    def header(f):
        return {"header.stamp": cdr.SLOT, "header.frame_id": f}

    def layout(entry, value):
        """A template of ``entry``'s layout with other constants (frames, names): another sender's message."""
        return cdr.template(entry.layout, value)

    pose = st.builds(lambda f, s, v: ("pose", layout(codec.POSE, {**header(f), "pose": cdr.SLOT}).encode(
        *s, v)), world, sec_ns, f7)
    odom = st.builds(lambda f, c, s, p, t: ("odometry", layout(codec.ODOMETRY, {
        **header(f), "child_frame_id": c, "pose": cdr.SLOT, "twist": cdr.SLOT}).encode(*s, p, t)),
        world, frame(BODY_FRAME), sec_ns, f7, f6)
    accel = st.builds(lambda f, s, v: ("accel", layout(codec.DISTURBANCE, {**header(f), "accel": cdr.SLOT})
                                       .encode(*s, v)), world, sec_ns, f6)

    @st.composite
    def rotor(draw):
        names = draw(name_lists)
        values = draw(st.lists(floats, min_size=len(names), max_size=len(names)))
        value = {**header(draw(frame(""))), "name": names, "position": 0, "velocity": len(names),
                 "effort": 0}
        if not names:  # no velocity slot: a message without numbers
            return "rotor_speeds", layout(codec.ROTOR_SPEEDS, value).encode(*draw(sec_ns))
        return "rotor_speeds", layout(codec.ROTOR_SPEEDS, value).encode(*draw(sec_ns), values)

    ref = st.builds(lambda f, j, s, t, v: ("reference", layout(codec.REFERENCE, {
        **header(f), "joint_names": [j], "points": [{"transforms": [{"transform": cdr.SLOT}],
                                                             "velocities": [{"twist": cdr.SLOT}],
                                                             "accelerations": []}]}).encode(*s, t, v)),
        world, frame(BODY_FRAME), sec_ns, f7, f6)
    clock = st.builds(lambda s: ("clock", codec.CLOCK.template.encode(*s)), sec_ns)
    fast = st.builds(lambda k, pose6, vel6, omega: ("any", [
        codec.POSE.encode(k, PERIOD, pose6), codec.ODOMETRY.encode(k, PERIOD, pose6, vel6),
        codec.DISTURBANCE.encode(k, PERIOD, vel6), codec.ROTOR_SPEEDS.encode(k, PERIOD, omega),
        codec.REFERENCE.encode(k, PERIOD, pose6, vel6), codec.CLOCK.encode(k, PERIOD)]),
        steps, st.lists(plain, min_size=6, max_size=6), st.lists(plain, min_size=6, max_size=6),
        st.lists(plain, min_size=4, max_size=4))
    return pose | odom | accel | rotor() | ref | clock | fast


@st.composite
def damaged(draw):
    """A valid message, then truncated, extended, or with some bytes overwritten (or untouched)."""
    kind, data = draw(_valid_messages())
    if isinstance(data, list):
        data = draw(st.sampled_from(data))
    how = draw(st.sampled_from(["truncate", "truncate", "extend", "overwrite", "overwrite", "none"]))
    if how == "truncate":
        data = data[:draw(st.integers(0, max(0, len(data) - 1)))]
    elif how == "extend":
        data = data + draw(st.binary(min_size=1, max_size=16))
    elif how == "overwrite":
        buf = bytearray(data)
        for _ in range(draw(st.integers(1, 6))):
            i = draw(st.integers(0, len(buf) - 1))
            buf[i] = draw(st.sampled_from([0x00, 0xFF, 0x7F, 0x80, 0x01, 0xF0])) if draw(st.booleans()) \
                else draw(st.integers(0, 255))
        data = bytes(buf)
    return data


raw_bytes = (st.binary(max_size=600) | st.binary(max_size=600).map(lambda b: cdr.ENCAPSULATION + b) | damaged())

FROM_BYTES = {  # decode -> shape of what follows the step index
    codec.POSE.decode: 6,
    codec.ODOMETRY.decode: (6, 6),
    codec.DISTURBANCE.decode: 6,
    codec.ROTOR_SPEEDS.decode: 4,
    codec.REFERENCE.decode: (6, 6),
}
DECODERS = (cdr.decode_stamp, *(lambda data, e=entry: cdr.decode(e.layout, data) for entry in codec.BY_TYPE.values()))


@settings(FUZZ, max_examples=600)
@given(data=raw_bytes, period=st.sampled_from([PERIOD, codec.period_ns(500.0), codec.period_ns(333.0)]))
@example(data=codec.ODOMETRY.template.encode(  # yaw 45 deg: two 1e308 sum to inf
    0, 0, (0.0, 0.0, 0.0, *euler_to_quaternion(0.0, 0.0, math.pi / 4)), (1.7e308, 1.7e308, 0.0, 0.0, 0.0, 0.0)),
    period=PERIOD)
def test_from_bytes_is_finite_or_message_error(data, period):
    for convert, shape in FROM_BYTES.items():
        out = finite_or_message_error(lambda c=convert: c(data, period))
        if out is not None:
            k, *values = out
            assert isinstance(k, int) and k >= 0
            assert _shape(values[0] if len(values) == 1 else values) == shape, (convert.__doc__, out)
    k = finite_or_message_error(lambda: codec.step(data, period))
    assert k is None or (isinstance(k, int) and k >= 0)


@settings(FUZZ, max_examples=600)
@given(data=raw_bytes)
def test_cdr_decoders_return_or_raise_message_error(data):
    """The layout decoders do not validate values, but a malformed buffer is MessageError, nothing else."""
    for decode in DECODERS:
        try:
            decode(data)
        except MessageError as err:
            assert err.reason == "malformed", err


@FUZZ
@given(data=damaged(), memory=st.booleans())
def test_from_bytes_accepts_memoryview_and_bytearray_alike(data, memory):
    """What rclpy or rosbags hand over (bytes, bytearray, memoryview) reads the same as bytes."""
    other = memoryview(data) if memory else bytearray(data)
    for convert in FROM_BYTES:
        want = finite_or_message_error(lambda c=convert: c(data, PERIOD))
        got = finite_or_message_error(lambda c=convert: c(other, PERIOD))
        assert got == want, convert.__doc__
