"""Recording, reading, repairing and replaying rosbag2 bags (metadata version 9, Jazzy).

ROS-free modules (rosbags / mcap only): :mod:`.writer` (``BagWriter``),
:mod:`.reader` (``open_bag``, ``bag_info``), :mod:`.repair` (``repair_bag``),
:mod:`.player` (``play``: replay timing), :mod:`.qos`. rclpy is imported only by
the nodes :mod:`.recorder_node` and :mod:`.player_node` (and lazily by
``qos.qos_to_rclpy``).
"""

from .player import PlayStats, play
from .reader import (
    Bag,
    BagInfo,
    BagMessage,
    TopicInfo,
    bag_info,
    open_bag,
    read_messages,
)
from .repair import RepairReport, repair_bag
from .writer import BagWriter

__all__ = [
    "Bag",
    "BagInfo",
    "BagMessage",
    "BagWriter",
    "PlayStats",
    "RepairReport",
    "TopicInfo",
    "bag_info",
    "open_bag",
    "play",
    "read_messages",
    "repair_bag",
]
