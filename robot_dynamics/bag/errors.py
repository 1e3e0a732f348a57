"""Errors of the bag tools: each names the file and says what was found and what is missing."""
from robot_dynamics.exceptions import RobotDynamicsError


class BagError(RobotDynamicsError):
    """A bag (folder or .mcap file) that cannot be used as asked."""


class NotABagError(BagError, FileNotFoundError):
    """The path is neither a rosbag2 folder nor an MCAP file."""


class MissingTopicsError(BagError, LookupError):
    """The bag lacks topics the caller needs (the message lists what the bag has)."""


class UnknownMessageType(BagError, LookupError):
    """A message type whose definition cannot be found (not installed, no schema in the bag)."""
