"""Live streaming's cost: frame arrival -> its VMC bundle leaving, and what streaming does to the pipeline.

A feeder thread plays a 120 Hz glove in real time (the simulated performer's stream, one frame every
1/120 s handed to ``Pipeline.feed`` with its host arrival time, as a device thread does); the pipeline
thread segments, transfers (shipped model) and renders; an :class:`realtime.outputs.OutputHub` on the
pipeline's ``on_output`` hook streams to a VMC receiver (a UDP socket on loopback, drained by a thread)
and to LSL outlets (no consumer).

- ``stream_latency_ms_p99`` (p50, max): per frame, host arrival -> its bundle handed to the socket, over
  every frame of the streaming run (it includes waking the pipeline thread and, for the few frames that
  arrive while a gesture is being transferred, that wait).
- ``stream_bundles_per_frame`` (1.0: one bundle per frame), ``stream_bundles_per_s`` (the device's rate),
  ``stream_bones_per_bundle`` (17: lower arm, hand, 15 finger bones), ``stream_bundles_received``.
- ``stream_hook_entry_ms_p99``: per frame, host arrival -> the pipeline handing it to the hook (waking
  the pipeline thread, segmenting, rendering; for frames that arrive while a gesture is transferred, that
  wait too): the part of ``stream_latency_ms_p99`` that is the pipeline's, not the streaming's.
- ``stream_added_ms_p99`` (p50): per frame, the hook's entry -> its bundle handed to the socket: what
  streaming adds (converting, encoding, sending it and the frames before it in its block, plus LSL).
- ``stream_cpu_ms_per_frame``: CPU time of the pipeline thread inside the streaming hook (VMC and LSL),
  per frame: the streaming's own work, whatever else the machine runs.
- ``stream_end_to_ready_ms_p99`` vs ``nostream_end_to_ready_ms_p99``: the pipeline's gesture end (closing
  frame's arrival) -> transferred motion ready, with and without streaming, same input (without: the mean
  of a run before and one after, both in ``..._runs``, so the noise shows); ``..._delta``.
"""

from __future__ import annotations

import json
import socket
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

RATE = 120.0
SECONDS = 40.0


class _Receiver:
    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.1)
        self.count, self.last = 0, b""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.last = self.sock.recv(65536)
                self.count += 1
            except TimeoutError:
                continue

    def close(self) -> None:
        time.sleep(0.2)
        self._stop.set()
        self._thread.join()
        self.sock.close()


def _run(transfer, angles: np.ndarray, stream: bool) -> dict:
    from glove_io.frame import Frame
    from realtime.outputs import OutputHub, open_output
    from realtime.pipeline import Pipeline

    pipe = Pipeline(transfer, "angry")
    pipe.warm_up()
    hub = OutputHub()
    receiver = None
    if stream:
        receiver = _Receiver()
        hub.add(open_output(f"vmc://127.0.0.1:{receiver.sock.getsockname()[1]}"))
        hub.add(open_output(f"lsl://emoglove-bench-{uuid.uuid4().hex[:6]}?rate={RATE:g}"))
    hub.attach(pipe)
    pipe.on_gesture = hub.gesture_ended
    cpu = [0, 0]  # thread CPU ns spent in the hook, calls
    entry: list[np.ndarray] = []  # per frame: arrival -> the pipeline handing it to the hook, ms

    def timed_hook(times, host_times, live, output) -> None:
        entry.append((time.monotonic() - host_times) * 1e3)
        t = time.thread_time_ns()
        hub.frames(times, host_times, live, output)
        cpu[0] += time.thread_time_ns() - t
        cpu[1] += 1

    pipe.on_output = timed_hook
    pipe.start()
    t0 = time.monotonic()
    for i in range(len(angles)):  # a device thread: one frame per 1/120 s, stamped on arrival
        due = t0 + i / RATE
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        pipe.feed([Frame(angles[i], i, int(round(i * 1e6 / RATE)), time.monotonic())])
    wall = time.monotonic() - t0
    pipe.stop()
    stats = pipe.stats()
    out = {"end_to_ready_ms_p99": stats.end_to_ready_ms_p99, "gestures": stats.gestures,
           "frames": stats.frames_processed,
           "hook_cpu_ms_per_frame": cpu[0] / 1e6 / max(1, stats.frames_processed),
           "entry_ms": np.concatenate(entry) if entry else np.zeros(1)}
    out["entry_ms_p99"] = float(np.percentile(out["entry_ms"], 99))
    if stream:
        vmc, lsl = hub.outputs
        receiver.close()
        lat = np.array(vmc._latencies)  # the newest frames' (a bounded window), in order
        added = lat - out["entry_ms"][-len(lat):]  # per frame: the hook's entry -> its bundle sent
        from pythonosc.osc_bundle import OscBundle

        out.update(latency_ms_p99=float(np.percentile(lat, 99)), latency_ms_p50=float(np.percentile(lat, 50)),
                   latency_ms_max=float(lat.max()), added_ms_p99=float(np.percentile(added, 99)),
                   added_ms_p50=float(np.percentile(added, 50)), bundles=vmc.stats().packets,
                   received=receiver.count,
                   bundles_per_s=vmc.stats().packets / wall,
                   bones=sum(m.address == "/VMC/Ext/Bone/Pos" for m in OscBundle(receiver.last)),
                   lsl_latency_ms_p99=lsl.stats().latency_ms_p99,
                   errors=vmc.stats().errors + lsl.stats().errors)
        hub.close()
    return out


def bench(seconds: float = SECONDS) -> dict:
    from bench_pipeline import _model

    from glove_io.synth import SimulatedPerformer

    transfer, model = _model()
    angles, _ = SimulatedPerformer(None, "neutral", performer=2, seed=5, rate=RATE).read(int(seconds * RATE))
    off = _run(transfer, angles, stream=False)
    on = _run(transfer, angles, stream=True)
    off_again = _run(transfer, angles, stream=False)  # the same run twice without: how big the noise is
    return {
        "stream_model": model,
        "stream_latency_ms_p99": on["latency_ms_p99"], "stream_latency_ms_p50": on["latency_ms_p50"],
        "stream_latency_ms_max": on["latency_ms_max"], "stream_lsl_latency_ms_p99": on["lsl_latency_ms_p99"],
        "stream_bundles_per_frame": on["bundles"] / on["frames"], "stream_bundles_per_s": on["bundles_per_s"],
        "stream_bundles_received": on["received"], "stream_frames": on["frames"],
        "stream_bones_per_bundle": on["bones"], "stream_send_errors": on["errors"],
        "stream_end_to_ready_ms_p99": on["end_to_ready_ms_p99"],
        "nostream_end_to_ready_ms_p99": (off["end_to_ready_ms_p99"] + off_again["end_to_ready_ms_p99"]) / 2,
        "nostream_end_to_ready_ms_p99_runs": [off["end_to_ready_ms_p99"], off_again["end_to_ready_ms_p99"]],
        "stream_end_to_ready_ms_p99_delta": on["end_to_ready_ms_p99"]
        - (off["end_to_ready_ms_p99"] + off_again["end_to_ready_ms_p99"]) / 2,
        "stream_cpu_ms_per_frame": on["hook_cpu_ms_per_frame"],
        "stream_hook_entry_ms_p99": on["entry_ms_p99"],
        "stream_added_ms_p99": on["added_ms_p99"], "stream_added_ms_p50": on["added_ms_p50"],
        "stream_gestures": on["gestures"],
    }


if __name__ == "__main__":
    print(json.dumps(bench(), indent=1))
