"""LiveSession: the Qt-free core of a live glove session, driven by the GUI, ``emoglove run`` and tests.

One session owns a device (by URL), a device thread, a :class:`~realtime.pipeline.Pipeline` (with its
own thread) and, while recording, a :class:`glove_io.recording.RecordingWriter`.

- The device thread only reads the device and hands frames to the pipeline's ring (never waits on the
  pipeline, the model or the disk).
- The pipeline thread segments, transfers and plays back, and writes the recording (raw frames, gesture
  segments, transferred frames), so the writer is used from one thread only. Frames reach the recording
  through the ring: were the pipeline ever to fall a whole ring (8192 frames, 68 s at 120 Hz) behind, the
  overwritten frames would be missing from it too, and counted in ``PipelineStats.frames_lost``.
- :meth:`LiveSession.snapshot` copies out what a display needs (live and output pose, device and
  pipeline stats, gestures, recent traces, status) under short locks; it never waits for a gesture's
  transfer or a disk write.

A device that cannot be opened raises :class:`~glove_io.errors.DeviceOpenError` from :meth:`connect`
/ :meth:`start` and the snapshot says so; one that vanishes later is retried by the device itself while
the session keeps everything it has (status ``"reconnecting"``).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from glove_io.device import Device, DeviceStats, make_device
from glove_io.errors import BadInput
from glove_io.frame import Frame
from glove_io.labels import check_emotion
from glove_io.motion import HandMotion
from glove_io.skeleton import N_CHANNELS
from realtime.outputs import OutputHub
from realtime.pipeline import LIVE_MODEL_THREADS, GestureResult, Pipeline, PipelineStats
from realtime.ring_buffer import RingSlice
from realtime.segmenter import SegmenterConfig

U32 = 1 << 32


@dataclass
class SessionSnapshot:
    """What a display needs, copied out of the running session."""

    status: str  # "idle", "running", "reconnecting", "finished", "stopped", "error"
    error: str  # the last fault worth showing ("" when none)
    device_url: str
    connected: bool
    live_pose: np.ndarray | None  # (27, 3) degrees, the newest frame
    output_pose: np.ndarray | None  # (27, 3): the transferred hand (the live pose between gestures)
    left_hand: bool
    device: DeviceStats | None
    pipeline: PipelineStats | None
    gestures: list[dict]  # GestureResult.summary() per gesture, oldest first
    trace_times: np.ndarray  # (n,) seconds, recent input frames
    trace_input: np.ndarray  # (n, 81) degrees
    trace_output_times: np.ndarray  # (m,) seconds
    trace_output: np.ndarray  # (m, 81) degrees
    emotion: str
    strength: float
    recording: bool = False
    recording_path: str = ""
    recording_elapsed_s: float = 0.0
    in_gesture: bool = False
    extra: dict = field(default_factory=dict)


class LiveSession:
    """A live session (see the module docstring). ``transfer`` injects a model object (tests);
    otherwise :class:`realtime.transfer.EmotionTransfer` loads ``model_path`` at :meth:`start`."""

    def __init__(self, device_url: str = "sim://", model_path: str | Path | None = None,
                 emotion: str = "angry", strength: float = 1.0, *, transfer=None,
                 segmenter: SegmenterConfig | None = None, trace_frames: int = 600,
                 output_capacity: int = 36000, read_timeout_s: float = 0.05) -> None:
        self.device_url = device_url
        self.model_path = model_path
        self._emotion = check_emotion(emotion)
        self._strength = float(strength)
        self._transfer = transfer
        self._segmenter_config = segmenter
        self.trace_frames = trace_frames
        self.output_capacity = output_capacity
        self.read_timeout_s = read_timeout_s
        self.pipeline: Pipeline | None = None
        self.device: Device | None = None
        self._device_thread: threading.Thread | None = None
        self._device_stop = threading.Event()
        self._status = "idle"
        self._error = ""
        self._left_hand = False
        self._lock = threading.Lock()  # status, error, gesture summaries
        self._summaries: list[dict] = []
        self._rec_lock = threading.Lock()  # the writer, used from the pipeline thread
        self._writer = None
        self._rec_path: Path | None = None
        self._rec_started = 0.0
        self.outputs = OutputHub()  # live outputs (realtime.outputs): add/remove any time; the caller closes

    # -- life cycle ---------------------------------------------------------------------------------

    def start(self) -> None:
        """Load the model, start the pipeline thread and connect the device (DeviceOpenError if it fails)."""
        self._ensure_pipeline()
        if self.device is None:
            self.connect(self.device_url)

    def _ensure_pipeline(self) -> Pipeline:
        if self.pipeline is None:
            try:
                self.pipeline = self._make_pipeline()
            except BadInput as exc:
                self._set_status("error", str(exc))
                raise
        self.pipeline.start()
        return self.pipeline

    def stop(self) -> None:
        """Disconnect, let the pipeline finish what it has, close any recording."""
        self.disconnect()
        if self.pipeline is not None:
            self.pipeline.stop()
            self.pipeline.flush()
        if self._writer is not None:
            self.stop_recording()
        self._set_status("stopped", self._error)

    def __enter__(self) -> LiveSession:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def connect(self, url: str) -> None:
        """Open the device ``url`` (closing the current one) and start reading it."""
        self.disconnect()
        self.device_url = url
        try:
            device = make_device(url)
            device.open()
        except BadInput as exc:
            self._set_status("error", str(exc))
            raise
        try:
            self._ensure_pipeline()
        except BadInput:
            device.close()
            raise
        self.device = device
        self._device_stop.clear()
        self._device_thread = threading.Thread(target=self._device_loop, name="emoglove-device", daemon=True)
        self._device_thread.start()
        self._set_status("running", "")

    def disconnect(self) -> None:
        if self._device_thread is not None:
            self._device_stop.set()
            self._device_thread.join(timeout=5.0)
            self._device_thread = None
        if self.device is not None:
            try:
                self.device.close()
            finally:
                self.device = None
            self._set_status("idle", self._error)

    def wait_finished(self, timeout: float | None = None) -> bool:
        """Wait for a finite device (a replay) to deliver everything and the pipeline to catch up."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while self._device_thread is not None and self._device_thread.is_alive():
            if deadline is not None and time.monotonic() > deadline:
                return False
            self._device_thread.join(0.05)
        if self.pipeline is not None:
            while self.pipeline.stats().frames_processed + self.pipeline.stats().frames_lost \
                    < self.pipeline.input.written:
                if deadline is not None and time.monotonic() > deadline:
                    return False
                time.sleep(0.01)
            self.pipeline.flush()
        return True

    # -- controls -----------------------------------------------------------------------------------

    def set_emotion(self, name: str) -> None:
        self._emotion = check_emotion(name)
        if self.pipeline is not None:
            self.pipeline.set_emotion(name)

    def set_strength(self, value: float) -> None:
        if self.pipeline is not None:
            self.pipeline.set_strength(value)
        elif not 0.0 <= float(value) <= 1.0:
            raise BadInput(f"emotion strength must be in [0, 1], got {value}")
        self._strength = float(value)

    def replay_gesture(self, index: int) -> bool:
        """Play gesture ``index``'s transferred version again (current emotion); False if unknown."""
        return self.pipeline.replay_gesture(index) if self.pipeline is not None else False

    # -- recording ----------------------------------------------------------------------------------

    def start_recording(self, path: str | Path) -> None:
        """Record raw frames, gesture segments and transferred output to an MCAP file."""
        from glove_io.recording import RecordingWriter

        with self._rec_lock:
            if self._writer is not None:
                raise BadInput(f"{path}: already recording to {self._rec_path}")
            meta = {"emotion": self._emotion, "strength": self._strength,
                    "segmenter": (self._segmenter_config or SegmenterConfig()).as_dict()}
            try:
                self._writer = RecordingWriter(path, self.device_url, meta)
            except OSError as exc:
                raise BadInput(f"{path}: cannot write the recording: {exc.strerror or exc}") from None
            self._rec_path = Path(path)
            self._rec_started = time.monotonic()

    def stop_recording(self) -> Path | None:
        """Close the recording; returns its path (None when not recording)."""
        if self.pipeline is not None:
            self.pipeline.process()  # write what is still waiting in the ring
        with self._rec_lock:
            writer, self._writer = self._writer, None
            if writer is None:
                return None
            if self.device is not None:
                writer.set_device_stats(self.device.stats().as_dict())
            writer.close()
            return self._rec_path

    @property
    def recording_elapsed_s(self) -> float:
        return time.monotonic() - self._rec_started if self._writer is not None else 0.0

    def export_output(self, path: str | Path) -> Path:
        """Write the output hand (the transferred gestures between the live pose) held so far
        (up to ``output_capacity`` frames) as .mcap, .csv or .bvh."""
        from glove_io.recording import save_motion

        if self.pipeline is None or self.pipeline.output.written == 0:
            raise BadInput(f"{path}: nothing to export yet (no output frames)")
        held = self.pipeline.output.last(self.pipeline.output.capacity)
        times = held.times - held.times[0]
        keep = np.concatenate([[True], np.diff(times) > 0])  # strictly increasing for the writers
        motion = HandMotion(times[keep], held.angles[keep], self._left_hand,
                            meta={"source": "emoglove live output", "device_url": self.device_url})
        save_motion(path, motion)
        return Path(path)

    # -- read-out -----------------------------------------------------------------------------------

    def snapshot(self, traces: bool = True) -> SessionSnapshot:
        """A copy of the session's state; ``traces=False`` skips the recent-frames traces (cheaper)."""
        pipe = self.pipeline
        device = self.device
        dev_stats = None
        if device is not None:
            try:
                dev_stats = device.stats()
            except Exception as exc:  # a device's stats must not take the display down
                dev_stats = DeviceStats(last_error=str(exc))
        empty = np.zeros((0, N_CHANNELS))
        if pipe is not None:
            n = self.trace_frames if traces else 1
            inp = pipe.input.last(n)
            out = pipe.output.last(n)
            live = inp.angles[-1].copy() if len(inp) else None
            output = out.angles[-1].copy() if len(out) else None
            stats = pipe.stats()
            trace = (inp.times, inp.angles.reshape(len(inp), N_CHANNELS),
                     out.times, out.angles.reshape(len(out), N_CHANNELS))
        else:
            live = output = stats = None
            trace = (np.zeros(0), empty, np.zeros(0), empty)
        with self._lock:
            status, error, gestures = self._status, self._error, list(self._summaries)
        if status == "running" and dev_stats is not None and not dev_stats.connected:
            status = "reconnecting"
            error = error or dev_stats.last_error
        if stats is not None and stats.last_error and not error:
            error = stats.last_error
        return SessionSnapshot(
            status=status, error=error, device_url=self.device_url,
            connected=bool(dev_stats and dev_stats.connected), live_pose=live, output_pose=output,
            left_hand=self._left_hand, device=dev_stats, pipeline=stats, gestures=gestures,
            trace_times=trace[0], trace_input=trace[1], trace_output_times=trace[2], trace_output=trace[3],
            emotion=self._emotion, strength=self._strength, recording=self._writer is not None,
            recording_path=str(self._rec_path or ""), recording_elapsed_s=self.recording_elapsed_s,
            in_gesture=bool(stats and stats.in_gesture),
        )

    @property
    def gestures(self) -> list[GestureResult]:
        return list(self.pipeline.gestures) if self.pipeline is not None else []

    # -- internals ----------------------------------------------------------------------------------

    def _make_pipeline(self) -> Pipeline:
        transfer = self._transfer
        if transfer is None:
            from realtime.transfer import EmotionTransfer

            transfer = self._transfer = EmotionTransfer(self.model_path, threads=LIVE_MODEL_THREADS)
        pipe = Pipeline(transfer, self._emotion, self._strength, segmenter=self._segmenter_config,
                        output_capacity=self.output_capacity)
        pipe.warm_up()
        pipe.on_chunk = self._record_chunk
        pipe.on_gesture = self._on_gesture
        self.outputs.attach(pipe, left_hand=lambda: self._left_hand)
        return pipe

    def _set_status(self, status: str, error: str) -> None:
        with self._lock:
            self._status, self._error = status, error

    def _device_loop(self) -> None:
        device, pipe = self.device, self.pipeline
        assert device is not None and pipe is not None
        while not self._device_stop.is_set():
            try:
                frames = device.read(self.read_timeout_s)
            except Exception as exc:  # a device fault is shown, not fatal; the device reconnects itself
                self._set_status("running", f"{self.device_url}: {type(exc).__name__}: {exc}")
                time.sleep(0.1)
                continue
            if frames:
                self._left_hand = frames[-1].left_hand
                pipe.feed(frames)
            elif device.finished:  # the pipeline thread closes the last gesture after silence_s
                self._set_status("finished", self._error)
                return

    def _record_chunk(self, chunk: RingSlice) -> None:
        if self._writer is None:
            return
        with self._rec_lock:
            if self._writer is None:
                return
            for i in range(len(chunk)):
                self._writer.write_frame(Frame(chunk.angles[i], int(chunk.seq[i]),
                                               int(round(chunk.times[i] * 1e6)) % U32,
                                               float(chunk.host_times[i]), self._left_hand))

    def _on_gesture(self, result: GestureResult) -> None:
        summary = result.summary()
        self.outputs.gesture_ended(result)
        with self._lock:
            self._summaries.append(summary)
            del self._summaries[: -self.pipeline.gestures.maxlen]
        if self._writer is None:
            return
        with self._rec_lock:
            if self._writer is None:
                return
            to_host = result.closed_host_s - result.closed_at_s  # input clock -> host clock
            seg = result.segment
            self._writer.write_segment({**seg.as_dict(), "start_s": seg.start_s + to_host,
                                        "end_s": seg.end_s + to_host, "emotion": result.emotion,
                                        "strength": result.strength, "latency_ms": result.latency_ms})
            out = result.output
            if out is None or result.play_start_s is None:
                return
            t0 = result.play_start_s + to_host
            for i in range(len(out)):
                self._writer.write_transferred(
                    Frame(out.angles[i], i, 0, float(t0 + out.times[i] - out.times[0]), self._left_hand),
                    seg.index, result.emotion, result.strength)
