"""The codecs encode into one buffer per template (quad_gpebo_control/ros/cdr.py): each message is its own bytes,
equal to a fresh serialisation, whatever was encoded before."""

from __future__ import annotations

import pytest

from quad_gpebo_control.ros import cdr, codec

PNS = 1_000_000


@pytest.mark.parametrize("name", ["POSE", "ODOMETRY", "DISTURBANCE", "ROTOR_SPEEDS", "REFERENCE", "WRENCH", "CLOCK"])
def test_each_message_is_its_own_bytes(name):
    from rclpy.serialization import deserialize_message
    import importlib

    c = getattr(codec, name)
    values = {
        "POSE": lambda i: ([0.1 * i, -0.2, 1.0 + i, 0.01 * i, -0.02, 3.0],),
        "ODOMETRY": lambda i: ([0.1 * i, 0.2, 0.3, 0.01, 0.02 * i, 0.5], [1.0, -i, 0.5, 0.1, 0.2, 0.3]),
        "DISTURBANCE": lambda i: ([i, 2.0, 3.0, 4.0, 5.0, -6.0 * i],),
        "ROTOR_SPEEDS": lambda i: ([400.0 + i, 401.0, 402.0, 403.0 - i],),
        "REFERENCE": lambda i: ([0.1 * i, 0.2, 0.3, 0.01, 0.02, 0.03], [1.0, 2.0, i, 0.1, 0.2, 0.3]),
        "WRENCH": lambda i: ([10.0 + i, 0.1, -0.2, 0.3 * i],),
        "CLOCK": lambda i: (),
    }[name]
    first = c.encode(3, PNS, *values(1))
    second = c.encode(4, PNS, *values(2))
    assert first != second
    assert c.encode(3, PNS, *values(1)) == first  # nothing of the second message left in the buffer
    assert isinstance(first, bytes) and c.decode(first, PNS)[0] == 3  # the first bytes did not change
    package, _, msg = c.type.split("/")
    msg_type = getattr(importlib.import_module(f"{package}.msg"), msg)
    fresh = cdr.Template(c.template.data, c.template.slots)  # a template that never encoded anything
    assert fresh.encode(*c.template.decode_fast(second)) == second
    assert deserialize_message(second, msg_type) is not None  # rclpy reads it
