"""Exceptions that the CLI and the nodes turn into one-line messages (CLI exit code 2)."""


class BridgeMonitorError(Exception):
    """Base class: a user-facing error with a one-line message."""


class ScenarioError(BridgeMonitorError):
    """A scenario file or override is invalid; the message names the key."""


class InputError(BridgeMonitorError):
    """Input data (a pass, a bag, a baseline file) cannot be used."""
