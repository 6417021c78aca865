"""Live views for RViz / Foxglove: the flown and reference paths, and the vehicle.

Optional (node-local parameter ``viz``, off by default; ``sim.launch.py``
turns it on), all in the frame ``world`` (fixed frame of ``config/quad.rviz``):

==========================  ==============================  ==========  =====================================
topic (relative)            type                            publisher   content
==========================  ==============================  ==========  =====================================
``viz/flown_path``          ``nav_msgs/Path``               plant       true position and attitude
``viz/vehicle``             ``visualization_msgs/           plant       arms (one LINE_LIST) and four rotor
                            MarkerArray``                               discs, coloured by signed speed
``viz/reference_path``      ``nav_msgs/Path``               controller  the tracked reference (x_d, y_d,
                                                                        z_d, attitude of phi_d, theta_d,
                                                                        psi_d)
==========================  ==============================  ==========  =====================================

Cost in the 1 kHz loop: the nodes call :meth:`View.due` every step (one
integer comparison) and build messages only on the decimated steps
(``viz_rate``, 20 Hz by default). A path keeps the last ``viz_path_length``
poses as ready-made CDR elements (80 bytes each) and is published as raw
bytes (the concatenation), so a 1000-pose path costs a ``bytes.join``, not
1000 rclpy message conversions; the MarkerArray (5 markers) goes through
rclpy. QoS: reliable, keep-last 1, volatile (RViz's default subscription
matches it).

Rotor positions are the X layout implied by the paper's mixer
(:func:`quad_gpebo_control.model.mixer`: ``U2`` ~ ``-s1 + s2 + s3 - s4`` is the
moment ``y_i T_i``, ``U3`` ~ ``s1 - s2 + s3 - s4`` is ``-x_i T_i``): body
``(x, y) = l / sqrt2 * (-1, -1), (1, 1), (-1, 1), (1, -1)`` for rotors 1..4.
Colour: red for positive speed, blue for negative, the stronger the faster
(full at ``|w| >= speed_scale``), grey at 0.

There is no ``/tf``: ``tf2_msgs`` is not available as a wheel here (see
docs/nodes.md); every view is therefore given directly in ``world``.
"""

from __future__ import annotations

import math
import struct
from collections import deque
from typing import Sequence

from .cdr import ENCAPSULATION
from quad_gpebo_control.frames import euler_to_quaternion
from .topics import WORLD_FRAME

__all__ = ["View", "PathView", "VehicleView", "path_element", "path_bytes", "rotor_color", "rotor_positions",
           "FLOWN_PATH", "REFERENCE_PATH", "VEHICLE"]

FLOWN_PATH = "viz/flown_path"
REFERENCE_PATH = "viz/reference_path"
VEHICLE = "viz/vehicle"

_SQRT1_2 = math.sqrt(0.5)
_ROTOR_XY = ((-1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (1.0, -1.0))
_ELEMENT = struct.Struct("<iII6s6x7d")  # PoseStamped in a Path: stamp, frame_id "world", pad, pose (80 bytes)
_HEADER = struct.Struct("<iII6s")  # Path.header: stamp, frame_id 'world'
_FRAME = WORLD_FRAME.encode() + b"\x00"
assert len(_FRAME) == 6 and _ELEMENT.size == 80  # the layout below relies on both


def _qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _stamp(k: int, period_ns: int) -> tuple[int, int]:
    return divmod(k * period_ns, 1_000_000_000)


def path_element(sec: int, nanosec: int, position: Sequence[float], quaternion: Sequence[float]) -> bytes:
    """One ``geometry_msgs/PoseStamped`` of a ``nav_msgs/Path`` in frame ``world``, as CDR bytes.

    Offsets (counted from the end of the encapsulation header): the Path header
    takes 18 bytes, the pose count 4 more (padded to 24), so every element starts
    8-aligned and is exactly 80 bytes: stamp (8), frame_id (4 + 6), 2 padding
    bytes, 7 float64.
    """
    return _ELEMENT.pack(sec, nanosec, len(_FRAME), _FRAME, *position, *quaternion)


def path_bytes(sec: int, nanosec: int, elements: Sequence[bytes]) -> bytes:
    """A serialized ``nav_msgs/Path`` (frame ``world``) from :func:`path_element` pieces."""
    head = _HEADER.pack(sec, nanosec, len(_FRAME), _FRAME) + b"\x00\x00" + struct.pack("<I", len(elements))
    return ENCAPSULATION + head + b"".join(elements)


def rotor_positions(arm_length: float) -> list[tuple[float, float]]:
    """Body-frame (x, y) [m] of rotors 1..4 (see the module docstring)."""
    r = arm_length * _SQRT1_2
    return [(sx * r, sy * r) for sx, sy in _ROTOR_XY]


def rotor_color(speed: float, speed_scale: float) -> tuple[float, float, float]:
    """RGB of a rotor disc: red for w > 0, blue for w < 0, intensity |w| / speed_scale (capped), grey at 0."""
    t = 0.0 if not math.isfinite(speed) or speed_scale <= 0 else max(-1.0, min(1.0, speed / speed_scale))
    grey = 0.6 * (1.0 - abs(t))
    return (grey + max(t, 0.0), grey, grey + max(-t, 0.0))


class View:
    """Decimation: :meth:`due` is True on every ``round(control_rate / rate)``-th step."""

    def __init__(self, control_rate: float, rate: float):
        self.every = max(1, int(round(control_rate / rate)))

    def due(self, k: int) -> bool:
        return k % self.every == 0


class PathView(View):
    """A bounded ``nav_msgs/Path`` in ``world``, published (raw CDR) on decimated steps."""

    def __init__(self, node, topic: str, control_rate: float, rate: float, length: int):
        from nav_msgs.msg import Path

        super().__init__(control_rate, rate)
        self.period_ns = int(round(1e9 / control_rate))
        self.elements: deque[bytes] = deque(maxlen=length)
        self.publisher = node.create_publisher(Path, topic, _qos())

    def add(self, k: int, position: Sequence[float], euler: Sequence[float]) -> None:
        """Append step ``k``'s pose (position [m], Z-Y-X Euler angles [rad]) and publish the path."""
        if not all(math.isfinite(v) for v in (*position, *euler)):
            return  # a diverging vehicle: keep the path as it was
        sec, nanosec = _stamp(k, self.period_ns)
        self.elements.append(path_element(sec, nanosec, position, euler_to_quaternion(*euler)))
        self.publisher.publish(path_bytes(sec, nanosec, self.elements))


class VehicleView(View):
    """``visualization_msgs/MarkerArray`` of the vehicle: arms (LINE_LIST) and four rotor discs."""

    def __init__(self, node, topic: str, control_rate: float, rate: float, arm_length: float,
                 speed_scale: float):
        from geometry_msgs.msg import Point
        from visualization_msgs.msg import Marker, MarkerArray

        super().__init__(control_rate, rate)
        self.period_ns = int(round(1e9 / control_rate))
        self.speed_scale = speed_scale
        self.publisher = node.create_publisher(MarkerArray, topic, _qos())
        self.array = MarkerArray()
        rotors = rotor_positions(arm_length)
        arms = Marker(ns="vehicle", id=0, type=Marker.LINE_LIST, action=Marker.ADD)
        arms.scale.x = 0.03
        arms.color.r = arms.color.g = arms.color.b = 0.2
        arms.color.a = 1.0
        arms.points = [p for x, y in rotors for p in (Point(), Point(x=x, y=y))]
        arms.pose.orientation.w = 1.0
        markers = [arms]
        for i in range(len(rotors)):
            disc = Marker(ns="rotors", id=i + 1, type=Marker.CYLINDER, action=Marker.ADD)
            disc.scale.x = disc.scale.y = 0.6 * arm_length
            disc.scale.z = 0.02
            disc.color.a = 0.9
            disc.pose.orientation.w = 1.0
            markers.append(disc)
        for m in markers:
            m.header.frame_id = WORLD_FRAME
            m.frame_locked = False
        self.array.markers = markers
        self.rotors = rotors

    def add(self, k: int, position: Sequence[float], euler: Sequence[float], rotor_speeds: Sequence[float]) -> None:
        """Publish the vehicle at step ``k``: pose in ``world``, rotor discs coloured by ``rotor_speeds`` [rad/s]."""
        if not all(math.isfinite(v) for v in (*position, *euler)):
            return
        from quad_gpebo_control.frames import rotation_matrix

        sec, nanosec = _stamp(k, self.period_ns)
        px, py, pz = (float(v) for v in position)
        qx, qy, qz, qw = euler_to_quaternion(*euler)
        rot = rotation_matrix(*euler)
        arms, *discs = self.array.markers
        for m in self.array.markers:
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
        arms.pose.position.x, arms.pose.position.y, arms.pose.position.z = px, py, pz
        o = arms.pose.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
        for disc, (x, y), w in zip(discs, self.rotors, rotor_speeds):
            disc.pose.position.x = px + rot[0][0] * x + rot[0][1] * y
            disc.pose.position.y = py + rot[1][0] * x + rot[1][1] * y
            disc.pose.position.z = pz + rot[2][0] * x + rot[2][1] * y
            o = disc.pose.orientation
            o.x, o.y, o.z, o.w = qx, qy, qz, qw
            disc.color.r, disc.color.g, disc.color.b = rotor_color(float(w), self.speed_scale)
        self.publisher.publish(self.array)


class PlantViews(View):
    """The plant's views: flown path and vehicle, from the true state on decimated steps.

    The rotor speeds shown are those the plant integrated over the last period: :meth:`attach` wraps
    ``plant.step`` to remember them (only when the views are on).
    """

    def __init__(self, node, params, rate: float, length: int):
        super().__init__(params.control_rate, rate)
        a = params.actuator
        scale = a.rotor_speed_max if a.mode == "limited" else 2.0 * _hover_speed(params)
        self.path = PathView(node, FLOWN_PATH, params.control_rate, rate, length)
        self.vehicle = VehicleView(node, VEHICLE, params.control_rate, rate, params.model.arm_length, scale)
        self.omega: Sequence[float] = (0.0,) * 4

    def attach(self, plant) -> "PlantViews":
        step = plant.step

        def remembering_step(omega):
            self.omega = omega
            return step(omega)

        plant.step = remembering_step
        return self

    def publish(self, k: int, state: Sequence[float]) -> None:
        """Publish both views for step ``k`` (``state``: the plant's 12 values)."""
        position, euler = state[0:3], state[3:6]
        self.path.add(k, position, euler)
        self.vehicle.add(k, position, euler, self.omega)


def plant_views(node, cfg, plant) -> PlantViews | None:
    """The plant node's views (``cfg``: its SchemaParameters), or None with ``viz`` off."""
    if not cfg.extra("viz"):
        return None
    return PlantViews(node, cfg.params, cfg.extra("viz_rate"), cfg.extra("viz_path_length")).attach(plant)


def controller_view(node, cfg) -> PathView | None:
    """The controller's reference path, or None with ``viz`` off."""
    if not cfg.extra("viz"):
        return None
    return PathView(node, REFERENCE_PATH, cfg.params.control_rate, cfg.extra("viz_rate"),
                    cfg.extra("viz_path_length"))


def _hover_speed(p) -> float:
    m = p.model
    return math.sqrt(m.mass * m.gravity / (4.0 * m.c_t))
