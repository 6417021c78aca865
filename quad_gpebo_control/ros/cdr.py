"""CDR wire primitives for :mod:`.codec`: a layout language, templates and one general decoder.

Building and parsing rclpy message objects costs more than the control law
itself (measured on 2 cores: deserialising a ``nav_msgs/Odometry`` into
Python objects ~40-160 us, a ``PoseStamped`` ~20-70 us, serialising ~15-40
us), so the nodes subscribe with ``raw=True`` and publish ``bytes``, read and
written here with :mod:`struct` (a few microseconds per message). This module
knows the wire format only, nothing of topics, frames or the core: the
layouts of the six message types and what they carry are in :mod:`.codec`'s
table.

Format: classic CDR (XCDR1), little endian, as rmw_fastrtps produces it: a
4-byte encapsulation header ``00 01 00 00``, then the fields, each aligned to
its size counted from the end of the header; strings are a uint32 length
including the NUL, then the bytes; sequences a uint32 count, then the
elements. Padding bytes are written as zeros (rmw leaves them undefined), and
an empty ``float64[]`` is followed by alignment to 8, as rmw does. Anything else (big
endian, truncated data) raises :class:`~quad_gpebo_control.errors.MessageError`
(``malformed``).

A layout is a tuple of fields (:class:`Time`, :class:`String`,
:class:`Strings`, :class:`Doubles`, :class:`DoubleSeq`, :class:`Seq`,
:class:`Struct`) in the order of the ``.msg`` definition. From a layout and
the value tree of one message (constants, with :data:`SLOT` where the numbers
go) :func:`template` builds a :class:`Template` (encode = patch the numbers
into the pre-serialised bytes; decode_fast = the same bytes with other
numbers); :func:`decode` reads any message of the layout into a dict tree.
"""

from __future__ import annotations

import struct
from typing import Sequence

from quad_gpebo_control.errors import MessageError

__all__ = ["ENCAPSULATION", "SLOT", "Time", "String", "Strings", "Doubles", "DoubleSeq", "Seq", "Struct",
           "Template", "template", "decode", "decode_stamp", "leading_stamp_ns"]

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian
_BASE = 4  # alignment origin: after the encapsulation header

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")
_F64: dict[int, struct.Struct] = {}


def _f64(n: int) -> struct.Struct:
    st = _F64.get(n)
    if st is None:
        st = _F64[n] = struct.Struct(f"<{n}d")
    return st


class _Slot:
    """Marks where a template's numbers go (a stamp, a group of doubles)."""

    def __repr__(self) -> str:
        return "SLOT"


SLOT = _Slot()


class _Writer:
    """Serialises a value tree, recording where the :data:`SLOT` fields go."""

    def __init__(self):
        self.buf = bytearray(ENCAPSULATION)
        self.slots: dict[str, tuple[int, struct.Struct]] = {}

    def align(self, n: int) -> None:
        self.buf += b"\x00" * ((-(len(self.buf) - _BASE)) % n)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += _U32.pack(v)

    def slot(self, name: str, st: struct.Struct) -> None:
        if name in self.slots:
            raise ValueError(f"two slots named {name!r}")
        self.slots[name] = (len(self.buf), st)
        self.buf += b"\x00" * st.size


def _count(buf, off: int) -> tuple[int, int]:
    """A sequence's element count (checked against the buffer's size) and the offset after it."""
    off += (_BASE - off) % 4
    (n,) = _U32.unpack_from(buf, off)
    if n > len(buf):
        raise MessageError("malformed", "bad sequence length")
    return n, off + 4


# --------------------------------------------------------------------------
# Fields: each writes its value (template) and reads it back (general decoder)
# --------------------------------------------------------------------------

class Time:
    """``builtin_interfaces/Time`` or ``Duration`` (int32 sec, uint32 nanosec): ``(sec, nanosec)``.

    As a template value, :data:`SLOT` makes it the template's stamp; ``skip``
    fields are written as zero and not read.
    """

    def __init__(self, name: str, skip: bool = False):
        self.name, self.skip = name, skip

    def write(self, w: _Writer, value) -> None:
        w.align(4)
        if value is SLOT:
            w.slot("stamp", _STAMP)
        else:
            w.buf += _STAMP.pack(*(value or (0, 0)))

    def read(self, buf, off: int):
        off += (_BASE - off) % 4
        if self.skip:
            return None, off + 8
        return _STAMP.unpack_from(buf, off), off + 8


class String:
    """A ``string``."""

    def __init__(self, name: str):
        self.name = name

    def write(self, w: _Writer, value: str) -> None:
        data = value.encode() + b"\x00"
        w.u32(len(data))
        w.buf += data

    def read(self, buf, off: int):
        off += (_BASE - off) % 4
        (n,) = _U32.unpack_from(buf, off)
        off += 4
        end = off + n
        if n == 0 or end > len(buf) or buf[end - 1] != 0:
            raise MessageError("malformed", "bad string")
        return bytes(buf[off:end - 1]).decode(errors="replace"), end


class Doubles:
    """A fixed group of ``n`` float64 (one or several nested fixed-size messages, e.g. a Pose is 7).

    Template value :data:`SLOT` (the numbers go here) or None (zeros);
    ``skip`` fields are not read (their value is None).
    """

    def __init__(self, name: str, n: int, skip: bool = False):
        self.name, self.n, self.skip = name, n, skip
        self._st = _f64(n)

    def write(self, w: _Writer, value) -> None:
        w.align(8)
        if value is SLOT:
            w.slot(self.name, self._st)
        else:
            w.buf += b"\x00" * self._st.size

    def read(self, buf, off: int):
        off += (_BASE - off) % 8
        if self.skip:
            return None, off + self._st.size
        return self._st.unpack_from(buf, off), off + self._st.size


class DoubleSeq:
    """A ``float64[]``: a tuple. Template value: the element count; a non-zero count is a slot."""

    def __init__(self, name: str):
        self.name = name

    def write(self, w: _Writer, value: int) -> None:
        w.u32(value)
        w.align(8)  # also for an empty sequence, as rmw does
        if value:
            w.slot(self.name, _f64(value))

    def read(self, buf, off: int):
        n, off = _count(buf, off)
        if n == 0:
            return (), off
        off += (_BASE - off) % 8
        return _f64(n).unpack_from(buf, off), off + 8 * n


class Struct:
    """A nested message: a dict of its fields' values."""

    def __init__(self, name: str, fields: tuple):
        self.name, self.fields = name, fields
        self._readers = [(f.name, f.read) for f in fields]

    def write(self, w: _Writer, value: dict) -> None:
        for f in self.fields:
            f.write(w, value.get(f.name))

    def read(self, buf, off: int):
        out = {}
        for name, read in self._readers:
            out[name], off = read(buf, off)
        return out, off


class Seq:
    """A sequence: a list of its item's values; ``item`` is a field (e.g. :class:`String`) or the fields of a
    nested message (a tuple: the items are dicts)."""

    def __init__(self, name: str, item):
        self.name = name
        self._item = Struct(name, item) if isinstance(item, tuple) else item

    @property
    def fields(self) -> tuple:
        return self._item.fields

    def write(self, w: _Writer, value: Sequence) -> None:
        w.u32(len(value))
        for item in value:
            self._item.write(w, item)

    def read(self, buf, off: int):
        n, off = _count(buf, off)
        out = []
        for _ in range(n):
            item, off = self._item.read(buf, off)
            out.append(item)
        return out, off


class Strings(Seq):
    """A ``string[]``: a list of str."""

    def __init__(self, name: str):
        super().__init__(name, String(name))


# --------------------------------------------------------------------------
# Templates and the general decoder
# --------------------------------------------------------------------------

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
        self.encode = self._encoder()
        self.decode_fast = self._fast_decoder()

    def _fast_decoder(self):
        """``decode_fast(buf) -> (sec, nanosec, *groups) | None``: ``buf`` is this template with other numbers.

        Only a message of the template's length whose every other byte (frames,
        names, counts, padding, fixed fields) equals the template's takes this
        path: what :meth:`encode` produced does. Anything else (e.g. rmw's
        undefined padding bytes, other frames or sizes) returns None and needs
        the general decoder. Written out for up to two groups (the nodes' hot path).
        """
        size, (s_off, s_st), rest = len(self.data), self._stamp, self._rest
        constant = [(a, b, c) for a, b, c in self._constant if b > a]
        stamp = s_st.unpack_from

        def same(buf) -> bool:
            if len(buf) != size:
                return False
            for start, end, const in constant:
                if buf[start:end] != const:
                    return False
            return True

        if len(rest) == 1:
            (o0, u0), = [(o, st.unpack_from) for o, st in rest]

            def decode_fast(buf) -> tuple | None:
                if not same(buf):
                    return None
                sec, nanosec = stamp(buf, s_off)
                return sec, nanosec, u0(buf, o0)
        elif len(rest) == 2:
            (o0, u0), (o1, u1) = [(o, st.unpack_from) for o, st in rest]

            def decode_fast(buf) -> tuple | None:
                if not same(buf):
                    return None
                sec, nanosec = stamp(buf, s_off)
                return sec, nanosec, u0(buf, o0), u1(buf, o1)
        else:
            def decode_fast(buf) -> tuple | None:
                if not same(buf):
                    return None
                return (*stamp(buf, s_off), *(st.unpack_from(buf, o) for o, st in rest))
        return decode_fast

    def _encoder(self):
        """``encode(sec, nanosec, *groups) -> bytes``: the message bytes for a stamp and the value groups in
        slot order (after the stamp); written out for up to two groups (the nodes' hot path).

        The numbers are packed into one buffer kept by the template (only the slots change: the constant
        bytes stay as serialised), so a message costs one ``bytes`` copy and no other allocation; an encoder
        is therefore not for concurrent use by several threads (the nodes encode in their one callback thread).
        """
        buf, (s_off, s_st), rest = bytearray(self.data), self._stamp, self._rest
        stamp = s_st.pack_into
        if len(rest) == 0:
            def encode(sec: int, nanosec: int) -> bytes:
                stamp(buf, s_off, sec, nanosec)
                return bytes(buf)
        elif len(rest) == 1:
            (o0, p0), = [(o, st.pack_into) for o, st in rest]

            def encode(sec: int, nanosec: int, g0: Sequence[float]) -> bytes:
                stamp(buf, s_off, sec, nanosec)
                p0(buf, o0, *g0)
                return bytes(buf)
        elif len(rest) == 2:
            (o0, p0), (o1, p1) = [(o, st.pack_into) for o, st in rest]

            def encode(sec: int, nanosec: int, g0: Sequence[float], g1: Sequence[float]) -> bytes:
                stamp(buf, s_off, sec, nanosec)
                p0(buf, o0, *g0)
                p1(buf, o1, *g1)
                return bytes(buf)
        else:
            def encode(sec: int, nanosec: int, *groups: Sequence[float]) -> bytes:
                stamp(buf, s_off, sec, nanosec)
                for (off, st), values in zip(rest, groups):
                    st.pack_into(buf, off, *values)
                return bytes(buf)
        return encode


def template(layout: tuple, value: dict) -> Template:
    """The :class:`Template` of the message ``value`` (a dict tree with :data:`SLOT` leaves) of ``layout``."""
    w = _Writer()
    Struct("", layout).write(w, value)
    return Template(bytes(w.buf), w.slots)


def _check(buf) -> None:
    if buf[:4] != ENCAPSULATION:
        raise MessageError("malformed", f"not little-endian CDR (header {bytes(buf[:4]).hex()})")


def decode(layout: tuple | Struct, buf) -> dict:
    """Every field of a message of ``layout`` (fields, or their :class:`Struct`) as a dict tree (``skip``
    fields None); MessageError ``malformed``."""
    _check(buf)
    try:
        return (layout if isinstance(layout, Struct) else Struct("", layout)).read(buf, _BASE)[0]
    except struct.error as err:
        raise MessageError("malformed", f"truncated message ({err})") from None


def decode_stamp(buf) -> tuple[int, int]:
    """``(sec, nanosec)`` of a Clock, or of any message starting with a Header (MessageError ``malformed``)."""
    _check(buf)
    try:
        return _STAMP.unpack_from(buf, _BASE)
    except struct.error as err:
        raise MessageError("malformed", f"truncated message ({err})") from None


def leading_stamp_ns(buf) -> int:
    """Stamp (ns) of a message that begins with a Time, either endianness, unchecked (the recorder's time line)."""
    sec, nsec = (_STAMP if buf[1] else _STAMP_BE).unpack_from(buf, _BASE)
    return sec * 1_000_000_000 + nsec
