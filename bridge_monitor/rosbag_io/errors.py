"""One-line errors for bags (all InputError, so the CLI and the nodes exit 2)."""

from bridge_monitor.errors import InputError


class BagError(InputError):
    """A bag cannot be used."""


class BagNotFoundError(BagError):
    """The path does not exist."""


class NotABagError(BagError):
    """The path exists but holds no rosbag2 bag."""


class CorruptBagError(BagError):
    """The storage file is truncated or damaged; the message says where reading stopped."""


class MissingTopicsError(BagError):
    """The bag lacks topics the convoy needs."""


class UnknownMessageTypeError(BagError):
    """A topic has a message type that cannot be used here."""


class VehicleCountError(BagError):
    """The bag's convoy has another number of vehicles than the parameters say."""


class BagExistsError(BagError):
    """The output path exists already (bags are never overwritten)."""
