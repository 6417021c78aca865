"""Fuzzing the message converters: anything either reads as finite values or raises MessageError.

No DDS, no rclpy. Two ways in, as the nodes and the bag tools use them:

* duck-typed messages (``read_*`` of :mod:`quad_gpebo_control.ros.conversions`, what rosbags'
  objects go through): ``types.SimpleNamespace`` trees with random floats (NaN, +-inf, huge,
  subnormal), unit and non-unit quaternions, frames, wrong sequence lengths, wrong, missing or
  repeated rotor names, arrays as lists, tuples or numpy arrays;
* raw CDR bytes (``*_from_bytes``, the nodes' hot path, and :mod:`quad_gpebo_control.ros.cdr`'s
  decoders): random bytes, random bytes behind a valid encapsulation header, and valid messages of
  every layout (fast-path templates and other frames / names, which take the general decoder)
  truncated, extended or with random bytes overwritten.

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
from quad_gpebo_control.ros import cdr
from quad_gpebo_control.ros import conversions as conv
from quad_gpebo_control.ros.topics import BODY_FRAME, ROTOR_NAMES, WORLD_FRAME

FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
PERIOD = conv.period_ns(1000.0)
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


# ----------------------------------------------------------------------------- duck-typed messages

@FUZZ
@given(msg=pose_stamped_msgs())
def test_read_pose_stamped_is_finite_or_message_error(msg):
    finite_or_message_error(lambda: conv.read_pose_stamped(msg), 6)
    finite_or_message_error(lambda: conv.read_pose(msg.pose), 6)
    finite_or_message_error(lambda: conv.step_from_stamp(msg.header.stamp, PERIOD))


@FUZZ
@given(msg=odometry_msgs())
@example(msg=NS(header=NS(stamp=NS(sec=0, nanosec=0), frame_id=WORLD_FRAME), child_frame_id=BODY_FRAME,
                pose=NS(pose=NS(position=NS(x=0.0, y=0.0, z=0.0),
                                orientation=NS(x=0.0, y=math.sqrt(0.5), z=0.0, w=math.sqrt(0.5)))),
                twist=NS(twist=NS(linear=NS(x=0.0, y=0.0, z=0.0), angular=NS(x=0.0, y=0.0, z=1e300)))))
def test_read_odometry_is_finite_or_message_error(msg):
    finite_or_message_error(lambda: conv.read_odometry(msg), (6, 6))


@FUZZ
@given(msg=accel_msgs())
def test_read_accel_is_finite_or_message_error(msg):
    finite_or_message_error(lambda: conv.read_accel(msg), 6)


@FUZZ
@given(msg=joint_state_msgs())
def test_read_rotor_speeds_is_finite_or_message_error(msg):
    out = finite_or_message_error(lambda: conv.read_rotor_speeds(msg), 4)
    if out is not None:  # accepted: exactly the four rotors, reordered by name
        assert sorted(msg.name) == sorted(ROTOR_NAMES) and len(msg.velocity) == 4
        assert out == [float(msg.velocity[list(msg.name).index(n)]) for n in ROTOR_NAMES]


@FUZZ
@given(msg=reference_msgs())
def test_read_reference_is_finite_or_message_error(msg):
    finite_or_message_error(lambda: conv.read_reference(msg), (6, 6))


# ----------------------------------------------------------------------------- raw CDR bytes

def _valid_messages():
    """Valid CDR of every loop type: the fast-path layouts and others (general decoder)."""
    name_lists = st.permutations(list(ROTOR_NAMES)) | st.lists(
        st.sampled_from(list(ROTOR_NAMES) + ["rotor_5", ""]), max_size=5)
    f7, f6 = st.lists(floats, min_size=7, max_size=7), st.lists(floats, min_size=6, max_size=6)
    sec_ns = stamps
    world = frame(WORLD_FRAME)
    pose = st.builds(lambda f, s, v: ("pose", cdr.pose_stamped_template(f).encode(*s, v)), world, sec_ns, f7)
    odom = st.builds(lambda f, c, s, p, t: ("odometry", cdr.odometry_template(f, c).encode(*s, p, t)),
                     world, frame(BODY_FRAME), sec_ns, f7, f6)
    accel = st.builds(lambda f, s, v: ("accel", cdr.accel_stamped_template(f).encode(*s, v)), world, sec_ns, f6)

    @st.composite
    def rotor(draw):
        names = draw(name_lists)
        values = draw(st.lists(floats, min_size=len(names), max_size=len(names)))
        return "rotor_speeds", cdr.joint_state_template(draw(frame("")), names).encode(*draw(sec_ns), values)

    ref = st.builds(lambda f, j, s, t, v: ("reference", cdr.reference_template(f, j).encode(*s, t, v)),
                    world, frame(BODY_FRAME), sec_ns, f7, f6)
    clock = st.builds(lambda s: ("clock", cdr.clock_template().encode(*s)), sec_ns)
    fast = st.builds(lambda k, pose6, vel6, omega: ("any", [
        conv.pose_stamped_bytes(k, PERIOD, pose6), conv.odometry_bytes(k, PERIOD, pose6, vel6),
        conv.accel_bytes(k, PERIOD, vel6), conv.rotor_speeds_bytes(k, PERIOD, omega),
        conv.reference_bytes(k, PERIOD, pose6, vel6), conv.clock_bytes(k, PERIOD)]),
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

FROM_BYTES = {  # converter -> shape of what follows the step index
    conv.pose_stamped_from_bytes: 6,
    conv.odometry_from_bytes: (6, 6),
    conv.accel_from_bytes: 6,
    conv.rotor_speeds_from_bytes: 4,
    conv.reference_from_bytes: (6, 6),
}
DECODERS = (cdr.decode_stamp, cdr.decode_pose_stamped, cdr.decode_odometry, cdr.decode_accel_stamped,
            cdr.decode_joint_state, cdr.decode_reference)


@settings(FUZZ, max_examples=600)
@given(data=raw_bytes, period=st.sampled_from([PERIOD, conv.period_ns(500.0), conv.period_ns(333.0)]))
@example(data=cdr.odometry_template(WORLD_FRAME, BODY_FRAME).encode(  # yaw 45 deg: two 1e308 sum to inf
    0, 0, (0.0, 0.0, 0.0, *conv.euler_to_quaternion(0.0, 0.0, math.pi / 4)), (1.7e308, 1.7e308, 0.0, 0.0, 0.0, 0.0)),
    period=PERIOD)
def test_from_bytes_is_finite_or_message_error(data, period):
    for convert, shape in FROM_BYTES.items():
        out = finite_or_message_error(lambda c=convert: c(data, period))
        if out is not None:
            k, *values = out
            assert isinstance(k, int) and k >= 0
            assert _shape(values[0] if len(values) == 1 else values) == shape, (convert.__name__, out)
    k = finite_or_message_error(lambda: conv.step_from_bytes(data, period))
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
        assert got == want, convert.__name__
