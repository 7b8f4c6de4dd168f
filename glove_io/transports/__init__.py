"""Transports move bytes and nothing else: ``open()``, ``read(timeout) -> bytes``, ``write``, ``close``.

They raise :class:`glove_io.errors.TransportLost` when the link dies; the device
(:class:`glove_io.devices.stream.StreamDevice`) reconnects. Protocols live in :mod:`glove_io.protocols`.
"""
