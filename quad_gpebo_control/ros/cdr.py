"""Fast CDR encoding and decoding of the loop's six message types (the nodes' hot path).

Building and parsing rclpy message objects costs more than the control law
itself (measured on 2 cores: deserialising a ``nav_msgs/Odometry`` into
Python objects ~40-160 us, a ``PoseStamped`` ~20-70 us, serialising ~15-40
us), so the nodes subscribe with ``raw=True`` and publish ``bytes``, and this
module reads and writes the CDR bytes directly with :mod:`struct`
(a few microseconds per message). It knows message layouts only, nothing of
the core: :mod:`.conversions` turns the fields into core values.

Format: classic CDR (XCDR1), little endian, as rmw_fastrtps produces it: a
4-byte encapsulation header ``00 01 00 00``, then the fields, each aligned to
its size counted from the end of the header; strings are a uint32 length
including the NUL, then the bytes; sequences a uint32 count, then the
elements. Padding bytes are written as zeros (rmw leaves them undefined), and
an empty ``float64[]`` is followed by alignment to 8, as rmw does. Anything else (big
endian, truncated data) raises :class:`~quad_gpebo_control.errors.MessageError`
(``malformed``); callers may then fall back to ``rclpy.serialization``.

Layouts (field order of the .msg definitions, Jazzy)::

    Header           int32 sec, uint32 nanosec, string frame_id
    PoseStamped      Header, Point (3 f64), Quaternion (4 f64)
    Odometry         Header, string child_frame_id, Pose (7 f64), f64[36],
                     Twist (6 f64), f64[36]
    AccelStamped     Header, Accel (6 f64)
    JointState       Header, string[] name, f64[] position, f64[] velocity, f64[] effort
    MultiDOFJointTrajectory  Header, string[] joint_names, Point[] points with
                     Transform[] (7 f64), Twist[] (6 f64), Twist[] accelerations,
                     Duration time_from_start (int32, uint32)
    Clock            Time (int32 sec, uint32 nanosec)
"""

from __future__ import annotations

import struct
from typing import Sequence

from quad_gpebo_control.errors import MessageError

__all__ = ["ENCAPSULATION", "Template", "pose_stamped_template", "odometry_template", "accel_stamped_template",
           "joint_state_template", "reference_template", "clock_template", "decode_pose_stamped",
           "decode_odometry", "decode_accel_stamped", "decode_joint_state", "decode_reference",
           "decode_stamp"]

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian
_BASE = 4  # alignment origin: after the encapsulation header

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_F64 = {n: struct.Struct(f"<{n}d") for n in (3, 4, 6, 7, 36)}


class _Writer:
    """Builds a message once, recording where the variable fields go."""

    def __init__(self):
        self.buf = bytearray(ENCAPSULATION)
        self.slots: dict[str, tuple[int, struct.Struct]] = {}

    def align(self, n: int) -> None:
        self.buf += b"\x00" * ((-(len(self.buf) - _BASE)) % n)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += _U32.pack(v)

    def stamp(self, slot: str) -> None:
        self.align(4)
        self.slots[slot] = (len(self.buf), _STAMP)
        self.buf += _STAMP.pack(0, 0)

    def string(self, s: str) -> None:
        data = s.encode() + b"\x00"
        self.u32(len(data))
        self.buf += data

    def strings(self, items: Sequence[str]) -> None:
        self.u32(len(items))
        for s in items:
            self.string(s)

    def doubles(self, n: int, slot: str | None = None) -> None:
        self.align(8)
        if slot is not None:
            self.slots[slot] = (len(self.buf), _F64[n] if n in _F64 else struct.Struct(f"<{n}d"))
        self.buf += b"\x00" * (8 * n)

    def header(self, frame_id: str) -> None:
        self.stamp("stamp")
        self.string(frame_id)

    def empty_doubles(self) -> None:
        """An empty ``float64[]``: the count, then (as rmw does) alignment for the absent elements."""
        self.u32(0)
        self.align(8)

    def done(self) -> "Template":
        return Template(bytes(self.buf), self.slots)


class Template:
    """A serialised message with fixed strings and sizes; :meth:`encode` fills the numbers.

    ``slots`` maps a field group (``stamp``, ``pose``, ...) to its byte
    offset and :class:`struct.Struct`.
    """

    def __init__(self, data: bytes, slots: dict[str, tuple[int, struct.Struct]]):
        self.data = data
        self.slots = slots
        self._stamp = slots["stamp"]
        self._rest = [slot for name, slot in slots.items() if name != "stamp"]
        # the constant bytes: everything but the stamp and the value groups
        cuts = sorted([slots["stamp"]] + self._rest, key=lambda slot: slot[0])
        self._constant, start = [], 0
        for off, st in cuts:
            self._constant.append((start, off, data[start:off]))
            start = off + st.size
        self._constant.append((start, len(data), data[start:]))

    def decode_fast(self, buf: bytes) -> tuple | None:
        """``(sec, nanosec, *groups)`` if ``buf`` is this template with other numbers, else None.

        Only a message of the template's length whose every other byte (frames,
        names, counts, padding, fixed fields) equals the template's takes this
        path: what :meth:`encode` produced does. Anything else (e.g. rmw's
        undefined padding bytes, other frames or sizes) returns None and needs
        the general decoder.
        """
        if len(buf) != len(self.data):
            return None
        for start, end, const in self._constant:
            if buf[start:end] != const:
                return None
        off, st = self._stamp
        return (*st.unpack_from(buf, off), *(s.unpack_from(buf, o) for o, s in self._rest))

    def encode(self, sec: int, nanosec: int, *groups: Sequence[float]) -> bytes:
        """The message bytes for a stamp and the value groups in slot order (after the stamp)."""
        buf = bytearray(self.data)
        off, st = self._stamp
        st.pack_into(buf, off, sec, nanosec)
        for (off, st), values in zip(self._rest, groups):
            st.pack_into(buf, off, *values)
        return bytes(buf)


def pose_stamped_template(frame_id: str) -> Template:
    """``geometry_msgs/PoseStamped``: groups ``pose`` (x, y, z, qx, qy, qz, qw)."""
    w = _Writer()
    w.header(frame_id)
    w.doubles(7, "pose")
    return w.done()


def odometry_template(frame_id: str, child_frame_id: str) -> Template:
    """``nav_msgs/Odometry`` (zero covariances): groups ``pose`` (7), ``twist`` (6: linear, angular)."""
    w = _Writer()
    w.header(frame_id)
    w.string(child_frame_id)
    w.doubles(7, "pose")
    w.doubles(36)
    w.doubles(6, "twist")
    w.doubles(36)
    return w.done()


def accel_stamped_template(frame_id: str) -> Template:
    """``geometry_msgs/AccelStamped``: group ``accel`` (6: linear, angular)."""
    w = _Writer()
    w.header(frame_id)
    w.doubles(6, "accel")
    return w.done()


def joint_state_template(frame_id: str, names: Sequence[str]) -> Template:
    """``sensor_msgs/JointState`` with ``velocity`` only: group ``velocity`` (len(names))."""
    w = _Writer()
    w.header(frame_id)
    w.strings(names)
    w.empty_doubles()  # position
    w.u32(len(names))
    w.doubles(len(names), "velocity")
    w.empty_doubles()  # effort
    return w.done()


def reference_template(frame_id: str, joint_name: str) -> Template:
    """``trajectory_msgs/MultiDOFJointTrajectory``, one joint, one point with one transform and one
    velocity, no accelerations, zero time_from_start: groups ``transform`` (7), ``velocity`` (6)."""
    w = _Writer()
    w.header(frame_id)
    w.strings([joint_name])
    w.u32(1)  # points
    w.u32(1)  # transforms
    w.doubles(7, "transform")
    w.u32(1)  # velocities
    w.doubles(6, "velocity")
    w.u32(0)  # accelerations
    w.align(4)
    w.buf += _STAMP.pack(0, 0)  # time_from_start
    return w.done()


def clock_template() -> Template:
    """``rosgraph_msgs/Clock``."""
    w = _Writer()
    w.stamp("stamp")
    return w.done()


# --------------------------------------------------------------------------
# Decoding
# --------------------------------------------------------------------------

def _check(buf: bytes) -> None:
    if buf[:4] != ENCAPSULATION:
        raise MessageError("malformed", f"not little-endian CDR (header {bytes(buf[:4]).hex()})")


def _align(off: int, n: int) -> int:
    return off + ((-(off - _BASE)) % n)


def _string(buf: bytes, off: int) -> tuple[str, int]:
    off = _align(off, 4)
    (n,) = _U32.unpack_from(buf, off)
    off += 4
    end = off + n
    if n == 0 or end > len(buf) or buf[end - 1] != 0:
        raise MessageError("malformed", "bad string")
    return bytes(buf[off:end - 1]).decode(errors="replace"), end


def _count(buf: bytes, off: int) -> tuple[int, int]:
    """A sequence's element count (checked against the buffer's size) and the offset after it."""
    off = _align(off, 4)
    (n,) = _U32.unpack_from(buf, off)
    if n > len(buf):
        raise MessageError("malformed", "bad sequence length")
    return n, off + 4


def _strings(buf: bytes, off: int) -> tuple[list[str], int]:
    n, off = _count(buf, off)
    out = []
    for _ in range(n):
        s, off = _string(buf, off)
        out.append(s)
    return out, off


def _doubles(buf: bytes, off: int, n: int) -> tuple[tuple, int]:
    off = _align(off, 8)
    st = _F64.get(n) or struct.Struct(f"<{n}d")
    return st.unpack_from(buf, off), off + 8 * n


def _double_seq(buf: bytes, off: int) -> tuple[tuple, int]:
    n, off = _count(buf, off)
    if n == 0:
        return (), off
    return _doubles(buf, off, n)


def _header(buf: bytes) -> tuple[int, int, str, int]:
    _check(buf)
    sec, nanosec = _STAMP.unpack_from(buf, 4)
    frame, off = _string(buf, 12)
    return sec, nanosec, frame, off


def _guard(fn):
    def wrapper(buf):
        try:
            return fn(buf)
        except struct.error as err:
            raise MessageError("malformed", f"truncated message ({err})") from None
    wrapper.__doc__ = fn.__doc__
    wrapper.__name__ = fn.__name__
    return wrapper


@_guard
def decode_stamp(buf: bytes) -> tuple[int, int]:
    """``(sec, nanosec)`` of a Clock, or of any message starting with a Header."""
    _check(buf)
    return _STAMP.unpack_from(buf, 4)


def _header_and_doubles(n: int, name: str, doc: str):
    """A decoder of a Header followed by ``n`` doubles: ``(sec, nanosec, frame_id, values)``."""
    def decode(buf: bytes) -> tuple[int, int, str, tuple]:
        sec, nanosec, frame, off = _header(buf)
        values, _ = _doubles(buf, off, n)
        return sec, nanosec, frame, values
    decode.__doc__, decode.__name__ = doc, name
    return _guard(decode)


decode_pose_stamped = _header_and_doubles(7, "decode_pose_stamped",
                                          "``(sec, nanosec, frame_id, (x, y, z, qx, qy, qz, qw))``.")
decode_accel_stamped = _header_and_doubles(6, "decode_accel_stamped",
                                           "``(sec, nanosec, frame_id, (linear xyz, angular xyz))``.")


@_guard
def decode_odometry(buf: bytes) -> tuple[int, int, str, str, tuple, tuple]:
    """``(sec, nanosec, frame_id, child_frame_id, pose (7), twist (6))`` (covariances skipped)."""
    sec, nanosec, frame, off = _header(buf)
    child, off = _string(buf, off)
    pose, off = _doubles(buf, off, 7)
    off = _align(off, 8) + 8 * 36
    twist, _ = _doubles(buf, off, 6)
    return sec, nanosec, frame, child, pose, twist


@_guard
def decode_joint_state(buf: bytes) -> tuple[int, int, str, list, tuple, tuple, tuple]:
    """``(sec, nanosec, frame_id, names, position, velocity, effort)``."""
    sec, nanosec, frame, off = _header(buf)
    names, off = _strings(buf, off)
    position, off = _double_seq(buf, off)
    velocity, off = _double_seq(buf, off)
    effort, _ = _double_seq(buf, off)
    return sec, nanosec, frame, names, position, velocity, effort


@_guard
def decode_reference(buf: bytes) -> tuple[int, int, str, list, list]:
    """``(sec, nanosec, frame_id, joint_names, points)``; each point is
    ``(transforms [7-tuples], velocities [6-tuples], accelerations [6-tuples])``."""
    sec, nanosec, frame, off = _header(buf)
    names, off = _strings(buf, off)
    off = _align(off, 4)
    (npoints,) = _U32.unpack_from(buf, off)
    off += 4
    points = []
    for _ in range(min(npoints, len(buf))):
        groups = []
        for size in (7, 6, 6):
            n, off = _count(buf, off)
            items = []
            for _ in range(n):
                values, off = _doubles(buf, off, size)
                items.append(values)
            groups.append(items)
        off = _align(off, 4) + 8  # time_from_start
        points.append(tuple(groups))
    return sec, nanosec, frame, names, points
