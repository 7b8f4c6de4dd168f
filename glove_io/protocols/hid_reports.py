"""The binary byte stream carried in 64-byte HID input reports (docs/protocols.md).

A report is ``report id (1 byte), payload length n (1 byte, 1..62), n payload bytes``, zero-padded
to 64 bytes. Reports carry an arbitrary slice of the stream of 174-byte frames: a frame may span
several reports and a report may end in the middle of one; :class:`~glove_io.protocols.binary.
BinaryDecoder` puts them back together. A report with a bad length or a foreign report id is
counted and dropped (its bytes are lost, which the binary decoder then sees as a CRC failure or a
sequence gap).
"""

from __future__ import annotations

REPORT_SIZE = 64
MAX_PAYLOAD = REPORT_SIZE - 2  # 62
DEFAULT_REPORT_ID = 0x01


def encode_reports(stream: bytes, report_id: int = DEFAULT_REPORT_ID) -> list[bytes]:
    """Cut ``stream`` into 64-byte input reports (the last one short of payload, zero-padded)."""
    reports = []
    for start in range(0, len(stream), MAX_PAYLOAD):
        chunk = stream[start:start + MAX_PAYLOAD]
        reports.append(bytes((report_id, len(chunk))) + chunk + bytes(MAX_PAYLOAD - len(chunk)))
    return reports


class HidReportDecoder:
    """Unwraps input reports back into the byte stream; never raises on what the device sends."""

    def __init__(self, report_id: int = DEFAULT_REPORT_ID) -> None:
        self.report_id = report_id
        self.reports = 0
        self.bad_length = 0  # n outside 1..62, or more than the report holds
        self.foreign_reports = 0  # another report id (a device with several report types)

    def counters(self) -> dict[str, int]:
        return {"reports": self.reports, "bad_report_length": self.bad_length,
                "foreign_reports": self.foreign_reports}

    def unwrap(self, report: bytes | bytearray | list[int]) -> bytes:
        """The payload of one report, or ``b""`` if the report is rejected (and counted)."""
        self.reports += 1
        if len(report) < 2:
            self.bad_length += 1
            return b""
        if report[0] != self.report_id:
            self.foreign_reports += 1
            return b""
        n = report[1]
        if not isinstance(n, int) or not 1 <= n <= MAX_PAYLOAD or n > len(report) - 2:
            self.bad_length += 1
            return b""
        try:
            return bytes(report[2:2 + n])
        except (TypeError, ValueError):  # a list holding something other than bytes 0..255
            self.bad_length += 1
            return b""
