"""Decoding speed against the fastest link (target: at least 100x).

The link: 921600 baud, 10 bits per byte on the wire, 174-byte frames -> about 529 frames/s.
Binary decoding is timed on a stream cut into 4 KiB reads (what a serial read returns under load),
Senso decoding on newline-delimited position packets in the same chunking.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from glove_io.frame import Frame
from glove_io.protocols.binary import FRAME_SIZE, BinaryDecoder, encode_frames
from glove_io.protocols.senso import SensoDecoder, encode_senso_packet

LINK_BAUD = 921600
LINK_FRAMES_PER_S = LINK_BAUD / 10 / FRAME_SIZE
_CHUNK = 4096


def _frames(n: int) -> list[Frame]:
    rng = np.random.default_rng(0)
    return [Frame(rng.uniform(-90, 90, (27, 3)), seq=k, device_time_us=k * 1890) for k in range(n)]


def _rate(decoder_factory, stream: bytes, expected: int) -> float:
    decoder = decoder_factory()
    start = time.perf_counter()
    count = 0
    for pos in range(0, len(stream), _CHUNK):
        count += len(decoder.feed(stream[pos:pos + _CHUNK]))
    elapsed = time.perf_counter() - start
    assert count == expected, f"decoded {count} of {expected}"
    return count / elapsed


def _iqr(values: list[float]) -> float:
    if len(values) < 2:
        return 0.0
    q1, _, q3 = statistics.quantiles(values, n=4)
    return q3 - q1


def bench(repeats: int = 5) -> dict:
    frames = _frames(20000)
    binary = encode_frames(frames)
    senso = b"".join(encode_senso_packet(f) for f in frames[:4000])
    binary_rates = [_rate(BinaryDecoder, binary, len(frames)) for _ in range(repeats)]
    senso_rates = [_rate(SensoDecoder, senso, 4000) for _ in range(repeats)]
    median = statistics.median(binary_rates)
    return {
        "decode_frames_per_s": median,
        "decode_frames_per_s_spread": _iqr(binary_rates),
        "senso_decode_packets_per_s": statistics.median(senso_rates),
        "senso_decode_packets_per_s_spread": _iqr(senso_rates),
        "link_frames_per_s": LINK_FRAMES_PER_S,
        "decode_x_link": median / LINK_FRAMES_PER_S,
    }


if __name__ == "__main__":
    result = bench()
    print(f"binary decode: {result['decode_frames_per_s']:,.0f} frames/s "
          f"(IQR {result['decode_frames_per_s_spread']:,.0f}), {result['decode_x_link']:.0f}x the "
          f"{result['link_frames_per_s']:.0f} frames/s of a 921600-baud link")
    print(f"senso decode: {result['senso_decode_packets_per_s']:,.0f} packets/s")
