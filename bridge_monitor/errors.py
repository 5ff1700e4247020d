"""Exceptions that the CLI and the nodes turn into one-line messages (CLI exit code 2)."""

#: Longest message text; longer ones (a parser or a check quoting a long input value) are cut.
MAX_MESSAGE = 500


class BridgeMonitorError(Exception):
    """Base class: a user-facing error with a one-line message.

    ``str()`` guarantees the form whatever the message was built from: line breaks become spaces,
    and a text longer than ``MAX_MESSAGE`` is cut with its length noted."""

    def __str__(self) -> str:
        text = " ".join(super().__str__().splitlines())
        if len(text) > MAX_MESSAGE:
            text = f"{text[: MAX_MESSAGE - 30]}... ({len(text)} characters)"
        return text


class ScenarioError(BridgeMonitorError):
    """A scenario file or override is invalid; the message names the key."""


class InputError(BridgeMonitorError):
    """Input data (a pass, a bag, a baseline file) cannot be used."""
