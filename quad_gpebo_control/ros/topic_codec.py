"""How one table entry of :mod:`.codec` becomes ``encode`` / ``decode``: :class:`TopicCodec`, the field
markers :class:`Free` and :class:`Passed`, and the step <-> stamp arithmetic (:func:`period_ns`, :func:`step`).

:mod:`.codec` holds the table itself (one entry per topic) and the value conversions; this module knows the
wire layouts of :mod:`.cdr` and nothing of any topic.
"""

from __future__ import annotations

from typing import Callable

from quad_gpebo_control.errors import MessageError

from . import cdr
from .cdr import SLOT, Doubles, DoubleSeq, Seq, String, Strings, Struct, Time

__all__ = ["TopicCodec", "Free", "Passed", "period_ns", "stamp_from_step", "step"]

_NS = 1_000_000_000


def period_ns(rate: float) -> int:
    """Control period in integer nanoseconds, ``round(1e9 / rate)``."""
    return int(round(1e9 / float(rate)))


def stamp_from_step(k: int, period: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of step ``k`` (stamp ``k * period`` ns)."""
    return divmod(int(k) * int(period), _NS)


def _bad_stamp(ns: int, period: int) -> MessageError:
    return MessageError("bad_stamp", f"{ns} ns is not a step of the {period} ns period")


def _step_of(sec: int, nanosec: int, period: int) -> int:
    ns = sec * _NS + nanosec
    k, rest = divmod(ns, period)
    if rest or ns < 0:
        raise _bad_stamp(ns, period)
    return k


def step(data, period: int) -> int:
    """Step of a raw message's header stamp (or of a Clock), without reading the rest."""
    return _step_of(*cdr.decode_stamp(data), period)


class Free:
    """A field of our message that others may set freely: written as ``value``, not read."""

    def __init__(self, value):
        self.value = value


class Passed:
    """A field of our message that others may set otherwise: written as ``value``; the general decoder
    passes what it holds to ``values`` as a last argument (the fast path passes nothing)."""

    def __init__(self, value):
        self.value = value


def _written(value):
    """``value`` as the template writes it (markers unwrapped, recursively)."""
    if isinstance(value, (Free, Passed)):
        return _written(value.value)
    if isinstance(value, dict):
        return {k: _written(v) for k, v in value.items()}
    if isinstance(value, list) and value and isinstance(value[0], dict):
        return [_written(v) for v in value]
    return value


_STAMP, _GROUP, _PASSED, _FRAME, _NAMES, _COUNT, _STRUCT, _SEQ = range(8)


def _plan(fields: tuple, ours: dict, path: str = "") -> list:
    """What the general decoder checks and collects, field by field: ``(kind, name, want, where, sub)``.

    Against ``ours``: a String must equal it (``bad_frame``), a Strings too
    (``bad_names``), a sequence must have its size (``bad_length``); SLOT
    fields are collected as groups, :class:`Passed` ones as arguments;
    :class:`Free`, non-SLOT stamps and doubles are neither checked nor collected.
    """
    plan = []
    for f in fields:
        want, where = ours.get(f.name), path + f.name
        if isinstance(want, Free) or (isinstance(f, (Time, Doubles)) and want is not SLOT):
            continue
        if isinstance(want, Passed):
            plan.append((_PASSED, f.name, None, where, None))
        elif isinstance(f, Time):
            plan.append((_STAMP, f.name, None, where, None))
        elif isinstance(f, Doubles):
            plan.append((_GROUP, f.name, None, where, None))
        elif isinstance(f, String):
            plan.append((_FRAME, f.name, want, where, None))
        elif isinstance(f, Strings):
            plan.append((_NAMES, f.name, list(want), where, None))
        elif isinstance(f, DoubleSeq):
            plan.append((_COUNT, f.name, want, where, None))
        elif isinstance(f, Struct):
            plan.append((_STRUCT, f.name, None, where, _plan(f.fields, want, where + ".")))
        elif isinstance(f, Seq):
            plan.append((_SEQ, f.name, len(want), where,
                         [_plan(f.fields, w, f"{where}[{i}].") for i, w in enumerate(want)]))
        else:  # pragma: no cover
            raise TypeError(f"no plan for {f!r}")
    return plan


def _collect(plan: list, got: dict, groups: list, args: list) -> None:
    """Run a :func:`_plan` over a decoded message ``got``: MessageError at the first fault (field order)."""
    for kind, name, want, where, sub in plan:
        have = got[name]
        if kind == _GROUP:
            groups.append(have)
        elif kind == _STAMP:
            groups[0:0] = have  # the stamp goes first
        elif kind == _FRAME:
            if have != want:
                raise MessageError("bad_frame", f"{where} is {have!r}, expected {want!r}")
        elif kind == _STRUCT:
            _collect(sub, have, groups, args)
        elif kind == _PASSED:
            args.append(have)
        elif kind == _NAMES:
            if have != want:
                raise MessageError("bad_names", f"{where} are {have}, expected {want}")
        elif kind == _COUNT:
            if len(have) != want:
                raise MessageError("bad_length", f"{where} has {len(have)} elements, expected {want}")
            if want:
                groups.append(have)
        else:  # _SEQ
            if len(have) != want:
                raise MessageError("bad_length", f"{where} has {len(have)} elements, expected {want}")
            for item_plan, item in zip(sub, have):
                _collect(item_plan, item, groups, args)


class TopicCodec:
    """One topic's message: type, frames, layout, and ``encode`` / ``decode`` built from them.

    Parameters
    ----------
    topics : tuple of Topic
        The contract topics that carry this message (:mod:`.topics`).
    layout : tuple
        The wire layout, :mod:`.cdr` fields in ``.msg`` order.
    ours : dict
        The message we publish: a dict tree over the layout with
        :data:`~.cdr.SLOT` where the numbers go, constants that a message
        we read must also hold (frames, names, sizes), and :class:`Free` /
        :class:`Passed` for fields others may set otherwise.
    groups : callable
        ``groups(*values) -> tuple`` of the numbers of the slots (after the stamp).
    values : callable
        ``values(*groups[, *args]) -> tuple`` of the core values, validated.
    """

    def __init__(self, topics: tuple, layout: tuple, ours: dict, groups: Callable, values: Callable):
        self.topics = topics
        self.type = topics[0].type
        self.layout = layout
        self.ours = ours
        self.template = cdr.template(layout, _written(ours))
        self._root = Struct("", layout)
        self._plan = _plan(layout, ours)
        self.encode, self.decode = self._build(groups, values)

    def general(self, data) -> tuple:
        """``(sec, nanosec, *groups, *args)`` of any message of the type, checked against :attr:`ours`."""
        groups: list = []
        args: list = []
        _collect(self._plan, cdr.decode(self._root, data), groups, args)
        return (*groups, *args)

    def _build(self, groups: Callable, values: Callable):
        """``encode`` and ``decode``, written out for the arities of the table (the nodes' hot path)."""
        encode_t, fast, general = self.template.encode, self.template.decode_fast, self.general
        n_groups = len(self.template.slots) - 1

        def decode_any(data, period: int) -> tuple:
            fields = fast(data)
            if fields is None:
                fields = general(data)
            return (_step_of(fields[0], fields[1], period), *values(*fields[2:]))

        # the one- and two-group decoders below are the nodes' hot path: they write _step_of out
        # (the call to it, with its work, took 0.11 us against a 1.74 us pose decode here), and hand
        # anything but our own bytes to decode_any

        if n_groups == 1:
            def decode(data, period: int) -> tuple:
                fields = fast(data)
                if fields is None:
                    return decode_any(data, period)
                sec, nanosec, g0 = fields
                ns = sec * _NS + nanosec
                k, rest = divmod(ns, period)
                if rest or ns < 0:
                    raise _bad_stamp(ns, period)
                return (k, *values(g0))
        elif n_groups == 2:
            def decode(data, period: int) -> tuple:
                fields = fast(data)
                if fields is None:
                    return decode_any(data, period)
                sec, nanosec, g0, g1 = fields
                ns = sec * _NS + nanosec
                k, rest = divmod(ns, period)
                if rest or ns < 0:
                    raise _bad_stamp(ns, period)
                return (k, *values(g0, g1))
        else:
            decode = decode_any

        arity = groups.__code__.co_argcount
        if arity == 1:
            def encode(k: int, period: int, a) -> bytes:
                sec, nanosec = divmod(k * period, _NS)
                return encode_t(sec, nanosec, *groups(a))
        elif arity == 2:
            def encode(k: int, period: int, a, b) -> bytes:
                sec, nanosec = divmod(k * period, _NS)
                return encode_t(sec, nanosec, *groups(a, b))
        else:
            def encode(k: int, period: int, *core) -> bytes:
                sec, nanosec = divmod(k * period, _NS)
                return encode_t(sec, nanosec, *groups(*core))

        encode.__doc__ = f"CDR bytes of a {self.type} of step ``k``."
        decode.__doc__ = f"``(k, *values)`` of the CDR bytes of a {self.type}, validated."
        return encode, decode
