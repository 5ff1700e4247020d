"""Bag writing and reading with rosbags (MCAP, metadata version 9)."""

from bridge_monitor.rosbag_io.errors import (
    BagError,
    BagExistsError,
    BagNotFoundError,
    CorruptBagError,
    MissingTopicsError,
    NotABagError,
    UnknownMessageTypeError,
    VehicleCountError,
)
from bridge_monitor.rosbag_io.offline import BagPasses, read_bag_passes, read_passes
from bridge_monitor.rosbag_io.reader import Bag, Convoy, open_bag
from bridge_monitor.rosbag_io.writer import offered_qos, write_bag

__all__ = [
    "Bag",
    "BagError",
    "BagExistsError",
    "BagNotFoundError",
    "BagPasses",
    "Convoy",
    "CorruptBagError",
    "MissingTopicsError",
    "NotABagError",
    "UnknownMessageTypeError",
    "VehicleCountError",
    "offered_qos",
    "open_bag",
    "read_bag_passes",
    "read_passes",
    "write_bag",
]
