"""Live views (ros/viz.py): the raw Path bytes decode as rclpy's nav_msgs/Path, bounded and decimated;
the vehicle markers sit where the mixer puts the rotors, coloured by signed speed."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from quad_gpebo_control.params import ControllerParams, PlantParams
from quad_gpebo_control.ros import viz
from quad_gpebo_control.frames import euler_to_quaternion, rotation_matrix
from quad_gpebo_control.model import RigidBody, mixer


class _Pub:
    def __init__(self):
        self.sent = []

    def publish(self, msg):
        self.sent.append(msg)


class _Node:
    def __init__(self):
        self.pubs = {}

    def create_publisher(self, msg_type, topic, qos):
        self.pubs[topic] = (msg_type, _Pub())
        return self.pubs[topic][1]


def _decode_path(data: bytes):
    from nav_msgs.msg import Path
    from rclpy.serialization import deserialize_message

    return deserialize_message(data, Path)


def test_path_bytes_decode_as_nav_msgs_path():
    elements = [viz.path_element(k, 1000 * k, (0.1 * k, -2.5, 3.0 + k), euler_to_quaternion(0.1, -0.2, 0.3 * k))
                for k in range(3)]
    msg = _decode_path(viz.path_bytes(7, 123, elements))
    assert msg.header.frame_id == "world" and (msg.header.stamp.sec, msg.header.stamp.nanosec) == (7, 123)
    assert len(msg.poses) == 3
    for k, p in enumerate(msg.poses):
        assert p.header.frame_id == "world" and (p.header.stamp.sec, p.header.stamp.nanosec) == (k, 1000 * k)
        assert (p.pose.position.x, p.pose.position.y, p.pose.position.z) == (0.1 * k, -2.5, 3.0 + k)
        o = p.pose.orientation
        assert (o.x, o.y, o.z, o.w) == euler_to_quaternion(0.1, -0.2, 0.3 * k)
    assert len(_decode_path(viz.path_bytes(0, 0, [])).poses) == 0


def test_path_view_is_decimated_and_bounded():
    node = _Node()
    view = viz.PathView(node, viz.FLOWN_PATH, control_rate=1000.0, rate=20.0, length=5)
    assert view.every == 50
    published = [k for k in range(1000) if view.due(k)]
    assert published == list(range(0, 1000, 50))
    for k in published:
        view.add(k, (k * 1e-3, 0.0, 1.0), (0.0, 0.0, 0.0))
    view.add(1000, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0))  # a diverged state is not added
    sent = node.pubs[viz.FLOWN_PATH][1].sent
    assert len(sent) == len(published)
    last = _decode_path(sent[-1])
    assert [p.pose.position.x for p in last.poses] == pytest.approx([k * 1e-3 for k in published[-5:]])
    assert last.header.stamp.sec == 0 and last.header.stamp.nanosec == 950_000_000


def test_rotor_positions_follow_the_mixer():
    """A thrust on one rotor alone gives the roll/pitch moments y_i T and -x_i T of its position."""
    p = PlantParams()
    body = RigidBody.from_params(p.model)
    for i, (x, y) in enumerate(viz.rotor_positions(p.model.arm_length)):
        omega = [0.0] * 4
        omega[i] = 300.0
        u1, u2, u3, _ = mixer(omega, body)
        assert u2 == pytest.approx(y * u1) and u3 == pytest.approx(-x * u1)


def test_rotor_colour_by_signed_speed():
    assert viz.rotor_color(0.0, 500.0) == pytest.approx((0.6, 0.6, 0.6))
    assert viz.rotor_color(500.0, 500.0) == pytest.approx((1.0, 0.0, 0.0))
    assert viz.rotor_color(-900.0, 500.0) == pytest.approx((0.0, 0.0, 1.0))
    r, g, b = viz.rotor_color(250.0, 500.0)
    assert r > g == b > 0.0
    assert viz.rotor_color(math.nan, 500.0) == pytest.approx((0.6, 0.6, 0.6))


def test_plant_views_markers_and_path():
    node = _Node()
    p = PlantParams()
    cfg = SimpleNamespace(params=p, extra={"viz": True, "viz_rate": 100.0, "viz_path_length": 10}.__getitem__)
    plant = SimpleNamespace(step=lambda omega: None)
    views = viz.plant_views(node, cfg, plant)
    assert views.every == 10
    omega = [400.0, -400.0, 0.0, 800.0]
    plant.step(omega)
    state = [1.0, 2.0, 3.0, 0.1, -0.2, 0.5] + [0.0] * 6
    views.publish(10, state)
    (array,) = node.pubs[viz.VEHICLE][1].sent
    arms, *discs = array.markers
    assert all(m.header.frame_id == "world" for m in array.markers)
    assert (arms.pose.position.x, arms.pose.position.y, arms.pose.position.z) == (1.0, 2.0, 3.0)
    rot = rotation_matrix(0.1, -0.2, 0.5)
    assert len(discs) == 4
    for disc, (x, y), w in zip(discs, viz.rotor_positions(p.model.arm_length), omega, strict=True):
        want = [state[r] + rot[r][0] * x + rot[r][1] * y for r in range(3)]
        assert [disc.pose.position.x, disc.pose.position.y, disc.pose.position.z] == pytest.approx(want)
        colour = viz.rotor_color(w, views.vehicle.speed_scale)
        assert (disc.color.r, disc.color.g, disc.color.b) == pytest.approx(colour)
    assert len(_decode_path(node.pubs[viz.FLOWN_PATH][1].sent[0]).poses) == 1
    off = SimpleNamespace(params=p, extra={"viz": False}.__getitem__)
    assert viz.plant_views(_Node(), off, plant) is None
    assert viz.controller_view(_Node(), SimpleNamespace(params=ControllerParams(), extra=off.extra)) is None
