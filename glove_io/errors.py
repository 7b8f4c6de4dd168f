"""Errors a user can act on. The CLI turns :class:`BadInput` into one line on stderr and exit status 2."""

from __future__ import annotations


class BadInput(Exception):
    """Bad input from the user or a file: the message is one line naming the file/device and the fault."""


class DeviceOpenError(BadInput):
    """A device named by a URL could not be opened at start (names the device and the system's error)."""


class BadURL(BadInput):
    """A device URL that cannot be parsed or names an unknown scheme or option."""


class BadRecording(BadInput):
    """A recording (MCAP, CSV, BVH) that is truncated, foreign or malformed; names file and offset/row."""


class BadModel(BadInput):
    """A model file of the wrong shape or metadata."""


class TransportLost(Exception):
    """Raised by a transport when its link died (unplugged, socket closed); the device reconnects."""
