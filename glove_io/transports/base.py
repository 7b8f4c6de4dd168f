"""The transport interface every byte link implements (serial, HID, TCP)."""

from __future__ import annotations

from abc import ABC, abstractmethod


class Transport(ABC):
    """A byte link to a glove.

    ``open()`` raises ``OSError`` (or a subclass) when the link cannot be made; ``read`` and
    ``write`` raise :class:`~glove_io.errors.TransportLost` once it has died. ``read`` returns the
    bytes available, waiting up to ``timeout`` seconds for the first, and ``b""`` on a timeout.
    ``close()`` is idempotent, and ``open()`` may be called again after it (reconnecting).
    """

    #: what the link is, for messages ("serial /dev/ttyUSB0 at 921600 baud")
    description: str = ""

    @abstractmethod
    def open(self) -> None: ...

    @abstractmethod
    def read(self, timeout: float) -> bytes: ...

    @abstractmethod
    def write(self, data: bytes) -> None: ...

    @abstractmethod
    def close(self) -> None: ...

    @property
    @abstractmethod
    def is_open(self) -> bool: ...
