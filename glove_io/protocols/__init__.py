"""Sans-I/O wire protocols: bytes in, frames and counted errors out (no sockets, no threads).

- :mod:`glove_io.protocols.binary`: our own 174-byte frame for serial and HID.
- :mod:`glove_io.protocols.hid_reports`: that byte stream cut into 64-byte HID input reports.
- :mod:`glove_io.protocols.senso`: the Senso DK2 Data Provider's newline-delimited JSON.

Every decoder has ``feed(data) -> list[Frame]``, ``reset()`` (forget a partial frame after a
reconnect), ``errors``/``dropped`` totals and ``counters() -> dict``, and never raises on wire data.
"""
