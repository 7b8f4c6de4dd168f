"""The live path: frames in, gestures cut out, each re-performed with an emotion and played beside the hand.

Threads and hand-off
--------------------
The device thread calls :meth:`Pipeline.feed` (or ``feed_arrays``): it copies the frames into a
preallocated :class:`~realtime.ring_buffer.FrameRing` and sets an event; it never waits for the
pipeline. The pipeline thread (:meth:`Pipeline.start`), or a caller driving it synchronously
(:meth:`Pipeline.process`, as replay and the tests do), reads everything new from the ring, runs the
:class:`~realtime.segmenter.GestureSegmenter`, and for each ended gesture calls the transfer model
for all emotions (keyframes -> motion image -> ONNX -> keyframes -> timing -> spline; see below). The
chosen emotion's result is queued on a :class:`~realtime.playback.ClipPlayer` that plays it right
after the gesture, blended in and out of
the live pose, which passes through between gestures. Output poses are written, one per input frame,
into a second ring for whoever draws them.

What it could not keep up with is counted: frames overwritten in the input ring before the pipeline
read them (``frames_lost``) and transferred gestures dropped because too many were waiting to play
(``clips_dropped``). ``latency_ms`` is measured per gesture from the moment the segmenter closed it
to the transferred motion being ready to play; ``end_to_ready_ms`` also counts the wait in the ring
(from the closing frame's arrival on the host).

Every emotion of every gesture is computed; by default
(``played_first=True``) the emotion that plays now runs alone first (a batch of one) and the other four
in one batch right after its clip is queued, off the latency path. On the shipped model a batch of five
costs about seven times a batch of one on CPU (9.4 vs 1.3 ms median), so this halves the gesture-end to
output latency (7.7 vs 15.8 ms median, 15.7 vs 27.6 ms p99, measured on the loaded 2-core machine).
``played_first=False`` runs all five in a single batch before the clip is queued.

``transfer`` is any object with ``emotions`` and ``transfer_all(motion, strength=...) -> {emotion:
HandMotion}``, normally :class:`realtime.transfer.EmotionTransfer`.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from glove_io.errors import BadInput
from glove_io.frame import Frame
from glove_io.labels import check_emotion
from glove_io.motion import HandMotion
from realtime.playback import ClipPlayer
from realtime.ring_buffer import FrameRing
from realtime.segmenter import GestureSegmenter, Segment, SegmenterConfig

U32 = 1 << 32
#: onnxruntime intra-op threads for the live path's model: one gesture (5 small images) is too little work
#: to split, and on two cores shared with the device and GUI threads a second, spinning worker thread
#: made the median transfer about twice slower (18 vs 10 ms measured on the loaded 2-core machine)
LIVE_MODEL_THREADS = 1


class TransferModel(Protocol):
    emotions: tuple[str, ...]

    def transfer_all(self, motion: HandMotion, strength: float = 1.0) -> dict[str, HandMotion]: ...


class LazyOutputs(Mapping):
    """{emotion: HandMotion} of one gesture, computed on demand: :meth:`compute` runs the model once, in
    one batch, for the emotions not run yet; a motion is decoded from its image on first use. So only
    what plays now sits on the latency path."""

    def __init__(self, emotions: tuple[str, ...], run, decode) -> None:
        self._emotions = emotions
        self._run = run  # list of emotions -> their output images (one batch)
        self._decode = decode  # (image, emotion) -> HandMotion
        self._images: dict[str, np.ndarray] = {}
        self._done: dict[str, HandMotion] = {}

    def compute(self, emotions: tuple[str, ...] | list[str] | None = None) -> None:
        todo = [e for e in (emotions or self._emotions) if e not in self._images]
        if todo:
            self._images.update(zip(todo, self._run(todo), strict=True))

    def __getitem__(self, emotion: str) -> HandMotion:
        if emotion not in self._emotions:
            raise KeyError(emotion)
        if emotion not in self._done:
            if emotion not in self._images:
                self.compute()  # the rest in one batch
            self._done[emotion] = self._decode(self._images[emotion], emotion)
        return self._done[emotion]

    def __iter__(self):
        return iter(self._emotions)

    def __len__(self) -> int:
        return len(self._emotions)


def transfer_batch(transfer, motion: HandMotion, emotion: str, strength: float,
                   played_first: bool = False) -> Mapping[str, HandMotion]:
    """A gesture in every emotion; ``emotion``'s motion decoded at once, the others on first use.

    All emotions run in one model batch; with ``played_first`` only ``emotion`` runs now (a batch of
    one: about a seventh of the work of five on the shipped model) and the others in one batch when
    :meth:`LazyOutputs.compute` is called or one of them is used. Uses
    :class:`realtime.transfer.EmotionTransfer`'s steps (codec, condition, transfer_images, decode) where
    the object has them, else its ``transfer_all``.
    """
    steps = ("codec", "condition", "transfer_images", "_decode")
    if not all(hasattr(transfer, name) for name in steps):
        return transfer.transfer_all(motion, strength=strength)
    if hasattr(transfer, "prepare"):  # decoding that needs the input (detail, pass-through at strength 0)
        prepared = transfer.prepare(motion)
        image = prepared.image

        def decode(img: np.ndarray, e: str) -> HandMotion:
            return transfer.decode(img, prepared, e, strength)
    else:
        image = transfer.codec.encode(motion)
        # velocity layouts decode their timing from the image; the paper's angle-only layout needs the
        # input's keyframe times, so it keeps the input frames
        keep = motion if not getattr(transfer.codec, "has_velocity", True) else _timing_only(motion)

        def decode(img: np.ndarray, e: str) -> HandMotion:
            return transfer._decode(img, keep, e)

    def run(emotions: list[str]) -> np.ndarray:
        conditions = np.stack([transfer.condition(e, strength) for e in emotions])
        return transfer.transfer_images(np.repeat(image[None], len(emotions), axis=0), conditions)

    outputs = LazyOutputs(tuple(transfer.emotions), run, decode)
    outputs.compute([emotion] if played_first else None)
    outputs[emotion]  # noqa: B018 (decode the one that plays now)
    return outputs


@dataclass
class GestureResult:
    """One detected gesture and its transferred versions (every emotion, times from 0)."""

    segment: Segment
    outputs: Mapping[str, HandMotion]
    emotion: str  # the emotion chosen for playback when it ended
    strength: float
    latency_ms: float  # segmenter closed it -> transferred motion ready
    end_to_ready_ms: float  # closing frame arrived on the host -> transferred motion ready
    play_start_s: float | None = None  # on the input time axis
    error: str = ""
    closed_at_s: float = 0.0  # input time of the frame that closed the gesture
    closed_host_s: float = 0.0  # host monotonic arrival time of that frame

    @property
    def index(self) -> int:
        return self.segment.index

    @property
    def output(self) -> HandMotion | None:
        return self.outputs.get(self.emotion)

    def summary(self) -> dict:
        out = self.output
        return {**self.segment.as_dict(), "emotion": self.emotion, "strength": self.strength,
                "output_duration_s": out.duration if out is not None else None,
                "latency_ms": self.latency_ms, "play_start_s": self.play_start_s, "error": self.error}


@dataclass
class PipelineStats:
    frames_in: int = 0
    frames_processed: int = 0
    frames_lost: int = 0  # overwritten in the input ring before the pipeline read them
    gestures: int = 0
    gestures_rejected: int = 0  # shorter than the segmenter's minimum
    clips_dropped: int = 0  # transferred gestures dropped because too many were waiting to play
    transfer_errors: int = 0
    last_error: str = ""
    in_gesture: bool = False
    energy_deg_s: float = 0.0
    latency_ms_last: float = 0.0
    latency_ms_p50: float = 0.0
    latency_ms_p99: float = 0.0
    end_to_ready_ms_p99: float = 0.0
    emotion: str = ""
    strength: float = 1.0
    detail: dict = field(default_factory=dict)


def _timing_only(motion: HandMotion) -> HandMotion:
    """The motion's times, hand and labels without its angles (a zero-stride view), for decoding the other
    emotions later without keeping the gesture's frames alive."""
    angles = np.broadcast_to(np.zeros((1, 27, 3)), (len(motion), 27, 3))
    return HandMotion(motion.times, angles, motion.left_hand, meta=dict(motion.meta))


class DeviceClock:
    """Device timestamps (u32 microseconds, wrapping every 71.6 minutes) as a seconds clock that only
    goes forward; falls back to host time where the device clock does not advance."""

    def __init__(self) -> None:
        self._last_raw: int | None = None
        self._offset = 0
        self._last_s = 0.0
        self._last_host = 0.0

    def seconds(self, device_time_us: int, host_time_s: float) -> float:
        raw = int(device_time_us)
        if self._last_raw is None:
            t = raw * 1e-6
        elif raw > self._last_raw:
            t = (raw + self._offset) * 1e-6
        elif self._last_raw - raw > U32 // 2:  # u32 wrap-around
            self._offset += U32
            t = (raw + self._offset) * 1e-6
        else:  # stuck or reset device clock: advance by the host clock instead
            t = self._last_s + max(host_time_s - self._last_host, 1e-6)
            self._offset = int(round(t * 1e6)) - raw
        self._last_raw, self._last_s, self._last_host = raw, t, host_time_s
        return t


class Pipeline:
    """Segmentation, transfer and playback (see the module docstring)."""

    def __init__(self, transfer: TransferModel, emotion: str = "angry", strength: float = 1.0,
                 segmenter: GestureSegmenter | SegmenterConfig | None = None, ring_capacity: int = 8192,
                 blend_s: float = 0.15, max_queued: int = 4, history: int = 100,
                 output_capacity: int | None = None, played_first: bool = True) -> None:
        self.transfer = transfer
        self._emotion = check_emotion(emotion, tuple(transfer.emotions))
        self._strength = _check_strength(strength)
        self.segmenter = (segmenter if isinstance(segmenter, GestureSegmenter)
                          else GestureSegmenter(segmenter))
        self.input = FrameRing(ring_capacity)
        self.output = FrameRing(output_capacity or ring_capacity)  # output poses, one per input frame
        self.player = ClipPlayer(blend_s, max_queued)
        self.gestures: deque[GestureResult] = deque(maxlen=history)
        self._clock = DeviceClock()
        self._read_index = 0
        self._lost = 0
        self._processed = 0
        self._errors = 0
        self._last_error = ""
        self._latencies: deque[float] = deque(maxlen=2000)
        self._end_to_ready: deque[float] = deque(maxlen=2000)
        self._process_lock = threading.Lock()  # one consumer at a time (thread or synchronous caller)
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.silence_s = self.segmenter.config.gap_s  # wall time without frames that closes a gesture
        self._last_arrival = 0.0
        self.on_gesture = None  # optional callback(GestureResult), called from the pipeline thread
        self.on_chunk = None  # optional callback(RingSlice) with every block of input frames consumed
        self.keep_input = False  # keep each gesture's input frames in the history (offline tools, tests)
        self.played_first = played_first

    # -- controls (any thread) ----------------------------------------------------------------------

    @property
    def emotion(self) -> str:
        return self._emotion

    @property
    def strength(self) -> float:
        return self._strength

    def set_emotion(self, name: str) -> None:
        """Applies to the next gesture that ends."""
        self._emotion = check_emotion(name, tuple(self.transfer.emotions))

    def set_strength(self, value: float) -> None:
        self._strength = _check_strength(value)

    def warm_up(self) -> None:
        """Run one made-up gesture through the model so the first real one is not slowed by lazy set-up
        (codec construction, first-call allocations); not counted in the stats."""
        t = np.arange(60) / 120.0
        angles = np.zeros((60, 27, 3))
        angles[:, 7:27, 0] = 30.0 * np.sin(np.pi * t / t[-1])[:, None]
        try:
            self.transfer.transfer_all(HandMotion(t, angles), strength=self._strength)
        except Exception:  # a broken model shows up (and is counted) on the first real gesture
            pass

    # -- device side ----------------------------------------------------------------------------------

    def feed(self, frames: list[Frame]) -> None:
        """Device thread: copy frames into the ring and wake the pipeline (never waits for it)."""
        now = time.monotonic()
        for f in frames:
            host = f.host_time_s or now
            self.input.push(self._clock.seconds(f.device_time_us, host), f.angles, f.seq, host)
        if frames:
            self._last_arrival = now
            self._wake.set()

    def feed_arrays(self, times: np.ndarray, angles: np.ndarray, seq: np.ndarray | None = None,
                    host_times: np.ndarray | None = None) -> None:
        """Block version of :meth:`feed` for replays and benchmarks (times already in seconds)."""
        if host_times is None:
            host_times = np.full(len(times), time.monotonic())
        self.input.extend(times, angles, seq, host_times)
        self._last_arrival = time.monotonic()
        self._wake.set()

    # -- pipeline side ------------------------------------------------------------------------------

    def process(self) -> list[GestureResult]:
        """Consume every frame waiting in the input ring; returns the gestures that ended."""
        with self._process_lock:
            chunk = self.input.since(self._read_index)
            self._lost += chunk.lost
            self._read_index = chunk.stop
            if not len(chunk):
                return []
            if self.on_chunk is not None:
                self.on_chunk(chunk)
            return self._process_chunk(chunk.times, chunk.angles, chunk.host_times)

    def flush(self) -> list[GestureResult]:
        """Close an open gesture (the stream ended or went silent) and transfer it."""
        with self._process_lock:
            results = []
            latest = self.input.last(1)
            for seg in self.segmenter.flush():
                t, host = ((float(latest.times[0]), float(latest.host_times[0])) if len(latest)
                           else (seg.end_s, time.monotonic()))
                results.append(self._handle(seg, t, host, t))
            return results

    def run_motion(self, motion: HandMotion, block: int = 64) -> list[GestureResult]:
        """Synchronously push a whole motion through, ``block`` frames at a time (replay, tests)."""
        results: list[GestureResult] = []
        for a in range(0, len(motion), block):
            b = min(a + block, len(motion))
            self.feed_arrays(motion.times[a:b], motion.angles[a:b])
            results += self.process()
        return results + self.flush()

    def _process_chunk(self, times: np.ndarray, angles: np.ndarray, host: np.ndarray) -> list[GestureResult]:
        base = self.segmenter.frames_seen  # segmenter index of this chunk's first frame
        segments = self.segmenter.push(times, angles)
        results = []
        for seg in segments:
            k = min(max(seg.close_frame - base, 0), len(times) - 1)
            # the clip starts at the closing frame, whose output is rendered below with this chunk
            results.append(self._handle(seg, float(times[k]), float(host[k]), float(times[k])))
        self.output.extend(times, self.player.render(times, angles))
        self._processed += len(times)
        return results

    def _handle(self, seg: Segment, closed_at_s: float, arrival_host_s: float,
                play_at_s: float) -> GestureResult:
        t0 = time.perf_counter()
        emotion, strength = self._emotion, self._strength
        error = ""
        try:
            outputs = transfer_batch(self.transfer, seg.motion, emotion, strength, self.played_first)
        except Exception as exc:  # a model fault must not take the live path down: pass the hand through
            outputs, error = {}, f"{type(exc).__name__}: {exc}"
            self._errors += 1
            self._last_error = error
        ready = time.perf_counter()
        latency = (ready - t0) * 1e3
        end_to_ready = max(0.0, (time.monotonic() - arrival_host_s) * 1e3) if arrival_host_s else latency
        result = GestureResult(seg, outputs, emotion, strength, latency, end_to_ready, error=error,
                               closed_at_s=closed_at_s, closed_host_s=arrival_host_s)
        if not self.keep_input:
            seg.motion = _timing_only(seg.motion)  # the history keeps outputs, not the input frames
        if result.output is not None:
            clip = self.player.schedule(result.output, play_at_s, seg.index)
            result.play_start_s = clip.start_s if clip else None
        if isinstance(outputs, LazyOutputs):
            outputs.compute()  # played_first: the other emotions, in one batch, off the latency path
        self._latencies.append(latency)
        self._end_to_ready.append(end_to_ready)
        self.gestures.append(result)
        if self.on_gesture is not None:
            self.on_gesture(result)
        return result

    def replay_gesture(self, index: int, emotion: str | None = None) -> bool:
        """Play a past gesture's transferred version again (in ``emotion``, default the current one)."""
        emotion = check_emotion(emotion or self._emotion, tuple(self.transfer.emotions))
        for g in self.gestures:
            if g.index == index and emotion in g.outputs:
                latest = self.input.latest()
                self.player.schedule(g.outputs[emotion], latest[0] if latest else 0.0, index)
                return True
        return False

    # -- thread -------------------------------------------------------------------------------------

    def start(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="emoglove-pipeline", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        if self._thread is None:
            return
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=5.0)
        self._thread = None
        self.process()

    @property
    def running(self) -> bool:
        return self._thread is not None

    def _loop(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(0.02)
            self._wake.clear()
            try:
                self.process()
                # a glove that went silent: close the open gesture after silence_s of wall time
                if self.segmenter.in_gesture and time.monotonic() - self._last_arrival > self.silence_s:
                    self.flush()
            except Exception as exc:  # keep the thread alive; report the fault
                self._errors += 1
                self._last_error = f"{type(exc).__name__}: {exc}"

    # -- read-outs ----------------------------------------------------------------------------------

    @property
    def latencies_ms(self) -> np.ndarray:
        """Segmenter-closed -> transferred-ready times of the last 2000 gestures, oldest first."""
        return np.array(self._latencies)

    def stats(self) -> PipelineStats:
        lat = np.array(self._latencies) if self._latencies else np.zeros(1)
        e2r = np.array(self._end_to_ready) if self._end_to_ready else np.zeros(1)
        return PipelineStats(
            frames_in=self.input.written, frames_processed=self._processed, frames_lost=self._lost,
            gestures=self.segmenter.segments_emitted, gestures_rejected=self.segmenter.rejected,
            clips_dropped=self.player.dropped, transfer_errors=self._errors, last_error=self._last_error,
            in_gesture=self.segmenter.in_gesture, energy_deg_s=self.segmenter.energy,
            latency_ms_last=float(lat[-1]), latency_ms_p50=float(np.percentile(lat, 50)),
            latency_ms_p99=float(np.percentile(lat, 99)), end_to_ready_ms_p99=float(np.percentile(e2r, 99)),
            emotion=self._emotion, strength=self._strength,
        )


def _check_strength(value: float) -> float:
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise BadInput(f"emotion strength must be in [0, 1], got {value}")
    return value
