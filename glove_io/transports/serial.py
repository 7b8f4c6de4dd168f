"""Serial ports through pyserial (USB-serial adapters, Bluetooth SPP, and ptys in tests)."""

from __future__ import annotations

import serial as pyserial

from glove_io.errors import TransportLost
from glove_io.transports.base import Transport

DEFAULT_BAUD = 921600
_READ_CHUNK = 65536


class SerialTransport(Transport):
    def __init__(self, port: str, baud: int = DEFAULT_BAUD) -> None:
        self.port = port
        self.baud = baud
        self.description = f"serial {port} at {baud} baud"
        self._serial: pyserial.Serial | None = None

    @property
    def is_open(self) -> bool:
        return self._serial is not None

    def open(self) -> None:
        try:
            self._serial = pyserial.Serial(self.port, self.baud, timeout=0, write_timeout=1.0)
        except (pyserial.SerialException, ValueError) as exc:  # ValueError: a baud rate it rejects
            # pyserial wraps the OS error; keep its text ("[Errno 2] could not open port ...")
            raise OSError(str(exc)) from exc

    def read(self, timeout: float) -> bytes:
        ser = self._require()
        try:
            timeout = max(0.0, timeout)
            if ser.timeout != timeout:  # pyserial reconfigures the port on every assignment
                ser.timeout = timeout
            first = ser.read(1)  # waits up to timeout for the first byte
            if not first:
                return b""
            waiting = ser.in_waiting
            return first + (ser.read(min(waiting, _READ_CHUNK)) if waiting else b"")
        except (pyserial.SerialException, OSError) as exc:
            raise TransportLost(f"{self.description}: {exc}") from exc

    def write(self, data: bytes) -> None:
        ser = self._require()
        try:
            ser.write(data)
        except (pyserial.SerialException, OSError) as exc:
            raise TransportLost(f"{self.description}: {exc}") from exc

    def close(self) -> None:
        ser, self._serial = self._serial, None
        if ser is not None:
            try:
                ser.close()
            except (pyserial.SerialException, OSError):
                pass  # already gone

    def _require(self) -> pyserial.Serial:
        if self._serial is None:
            raise TransportLost(f"{self.description}: not open")
        return self._serial
