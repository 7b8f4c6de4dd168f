"""CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor; "123456789" -> 0x29B1).

``binascii.crc_hqx`` is exactly this CRC with the initial value passed in, table-driven in C, so
the decoder gets it at C speed without a hand-written table.
"""

from __future__ import annotations

import binascii

CRC_INIT = 0xFFFF
CHECK_VALUE = 0x29B1  # CRC of b"123456789", the catalogue check value


def crc16_ccitt_false(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/CCITT-FALSE of ``data``."""
    return binascii.crc_hqx(data, CRC_INIT)
