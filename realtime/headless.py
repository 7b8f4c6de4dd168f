"""The live pipeline without a window: replaying a recording through it, and running it on a device.

``replay_recording`` is what ``emoglove replay`` and the replay regression tests call: a recording's
frames pushed through the same :class:`~realtime.pipeline.Pipeline` the live path uses, block by block
as a device would deliver them (speed 0: as fast as possible, synchronously, so the gestures and their
transferred output are the same on every run). ``run_live`` is ``emoglove run`` (and ``replay --speed X``
with X > 0): a :class:`~realtime.session.LiveSession` on a device URL, printing stats as it goes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from glove_io.motion import HandMotion
from realtime.pipeline import LIVE_MODEL_THREADS, GestureResult, Pipeline, PipelineStats
from realtime.segmenter import SegmenterConfig

#: frames handed to the pipeline at a time in a replay (one second at 120 Hz; the result does not depend
#: on it, the speed does: fewer, larger blocks)
REPLAY_BLOCK = 120


@dataclass
class ReplayResult:
    path: str
    motion: HandMotion
    gestures: list[GestureResult]
    stats: PipelineStats
    wall_s: float
    segmenter: SegmenterConfig = field(default_factory=SegmenterConfig)

    @property
    def realtime_factor(self) -> float:
        """Seconds of motion per second of wall time."""
        return self.motion.duration / self.wall_s if self.wall_s > 0 else float("inf")

    def summary(self) -> dict:
        s = self.stats
        return {"file": self.path, "frames": len(self.motion), "duration_s": self.motion.duration,
                "gestures": len(self.gestures), "wall_s": self.wall_s,
                "realtime_factor": self.realtime_factor, "latency_ms_p50": s.latency_ms_p50,
                "latency_ms_p99": s.latency_ms_p99, "frames_lost": s.frames_lost,
                "transfer_errors": s.transfer_errors, "emotion": s.emotion, "strength": s.strength,
                "gesture_list": [g.summary() for g in self.gestures]}


def replay_motion(motion: HandMotion, transfer, emotion: str = "angry", strength: float = 1.0,
                  segmenter: SegmenterConfig | None = None, block: int = REPLAY_BLOCK,
                  path: str = "", played_first: bool = True) -> ReplayResult:
    """Push ``motion`` through a fresh pipeline as fast as possible; deterministic."""
    pipe = Pipeline(transfer, emotion, strength, segmenter=segmenter,
                    ring_capacity=max(8192, 4 * block), played_first=played_first)
    pipe.warm_up()
    t0 = time.perf_counter()
    gestures = pipe.run_motion(motion, block=block)
    wall = time.perf_counter() - t0
    return ReplayResult(path, motion, gestures, pipe.stats(), wall, pipe.segmenter.config)


def replay_hands(path: str | Path, transfer=None, emotion: str = "angry", strength: float = 1.0,
                 segmenter: SegmenterConfig | None = None, model_path: str | Path | None = None,
                 block: int = REPLAY_BLOCK) -> dict[str, ReplayResult]:
    """Every hand of a recording replayed on its own ({"right": ...} or {"left": ..., "right": ...})."""
    from glove_io.recording.io import load_hands

    hands = load_hands(path)
    if transfer is None:
        from realtime.transfer import EmotionTransfer

        transfer = EmotionTransfer(model_path, threads=LIVE_MODEL_THREADS)
    return {hand: replay_motion(motion, transfer, emotion, strength, segmenter, block, str(path))
            for hand, motion in hands.items()}


def replay_recording(path: str | Path, transfer=None, emotion: str = "angry", strength: float = 1.0,
                     segmenter: SegmenterConfig | None = None, model_path: str | Path | None = None,
                     block: int = REPLAY_BLOCK, hand: str | None = None) -> ReplayResult:
    """Replay a recording (.mcap/.csv/.bvh) through the pipeline as fast as possible (``hand``: which
    hand of a two-hand recording)."""
    from glove_io.recording import load_motion

    motion = load_motion(path, hand=hand)
    if transfer is None:
        from realtime.transfer import EmotionTransfer

        transfer = EmotionTransfer(model_path, threads=LIVE_MODEL_THREADS)
    return replay_motion(motion, transfer, emotion, strength, segmenter, block, str(path))


def stats_line(elapsed_s: float, snap) -> str:
    """One line of live stats: frames/s, frames, dropped, gestures, gesture-end-to-output latency."""
    d, p = snap.device, snap.pipeline
    fps = d.frames_per_s if d else 0.0
    frames = d.frames if d else 0
    dropped = d.dropped if d else 0
    parts = [f"{elapsed_s:6.1f} s", f"{fps:6.1f} frames/s", f"frames {frames}", f"dropped {dropped}",
             f"gestures {len(snap.gestures)}"]
    if p is not None:
        parts += [f"latency p50 {p.latency_ms_p50:.2f} ms p99 {p.latency_ms_p99:.2f} ms",
                  f"lost {p.frames_lost}"]
    if snap.status != "running":
        parts.append(snap.status + (f": {snap.error}" if snap.error else ""))
    return " | ".join(parts)


@dataclass
class LiveRunResult:
    elapsed_s: float
    frames: int
    gestures: list[dict]
    latency_ms_p50: float
    latency_ms_p99: float
    frames_lost: int
    recording: str | None
    status: str
    extra: dict = field(default_factory=dict)


def run_live(device_url: str, emotion: str, strength: float = 1.0, out: str | Path | None = None,
             duration_s: float | None = None, model_path: str | Path | None = None, transfer=None,
             report: Callable[[str], None] | None = print, interval_s: float = 1.0,
             stop: Callable[[], bool] | None = None) -> LiveRunResult:
    """Run the live pipeline on ``device_url`` until ``duration_s``, the device finishes, ``stop()`` says
    so, or Ctrl-C; ``report`` gets a stats line every ``interval_s``."""
    from realtime.session import LiveSession

    session = LiveSession(device_url, model_path, emotion, strength, transfer=transfer)
    session.start()
    t0 = time.monotonic()
    next_report = t0 + interval_s
    try:
        if out is not None:
            session.start_recording(out)
        while True:
            now = time.monotonic()
            snap = session.snapshot(traces=False)
            if duration_s is not None and now - t0 >= duration_s:
                break
            if snap.status == "finished" or (stop is not None and stop()):
                session.wait_finished(timeout=10.0)
                break
            if report is not None and now >= next_report:
                report(stats_line(now - t0, snap))
                next_report += interval_s
            time.sleep(0.05)
    except KeyboardInterrupt:
        pass  # Ctrl-C ends the run like --duration does; the recording is closed below
    finally:
        path = session.stop_recording() if out is not None else None
        session.stop()
    snap = session.snapshot(traces=False)
    elapsed = time.monotonic() - t0
    p = snap.pipeline
    result = LiveRunResult(elapsed, p.frames_in if p else 0, snap.gestures,
                           p.latency_ms_p50 if p else 0.0, p.latency_ms_p99 if p else 0.0,
                           p.frames_lost if p else 0, str(path) if path else None, snap.status)
    if report is not None:
        lat = [g["latency_ms"] for g in snap.gestures]
        report(f"done: {elapsed:.1f} s, {result.frames} frames, {len(snap.gestures)} gestures, "
               f"gesture-end-to-output latency p50 {np.median(lat) if lat else 0:.2f} ms "
               f"p99 {result.latency_ms_p99:.2f} ms, {result.frames_lost} frames lost"
               + (f", recorded to {path}" if path else ""))
    return result


def run_live_hands(device_urls: list[str], emotion: str, strength: float = 1.0,
                   out: str | Path | None = None, duration_s: float | None = None,
                   model_path: str | Path | None = None, transfer=None,
                   report: Callable[[str], None] | None = print,
                   interval_s: float = 1.0) -> dict[str, LiveRunResult]:
    """Two gloves, one per hand: a live session per hand (sharing one warmed model), each segmenting
    and transferring its own hand; with ``out``, one two-hand MCAP. Each session records its hand to
    ``out.<hand>.part.mcap`` and the two are merged into ``out`` at the end (a killed run leaves the two
    parts, each a readable one-hand recording)."""
    from glove_io.devices.hands import open_hand_devices
    from glove_io.recording.two_hands import merge_hand_recordings
    from realtime.session import LiveSession
    from realtime.transfer import EmotionTransfer

    devices = open_hand_devices(device_urls)  # BadInput when both claim one hand
    hands = [d.hand for d in devices]
    for device in devices:
        device.close()
    urls = [_with_hand(url, hand) for url, hand in zip(device_urls, hands, strict=True)]
    transfer = transfer or EmotionTransfer(model_path)
    sessions = {hand: LiveSession(url, model_path, emotion, strength, transfer=transfer)
                for hand, url in zip(hands, urls, strict=True)}
    parts = {hand: Path(out).with_name(f"{Path(out).stem}.{hand}.part.mcap") for hand in hands} if out else {}
    t0 = time.monotonic()
    next_report = t0 + interval_s
    for session in sessions.values():
        session.start()
    try:
        for hand, session in sessions.items():
            if out is not None:
                session.start_recording(parts[hand])
        while True:
            now = time.monotonic()
            snaps = {hand: s.snapshot(traces=False) for hand, s in sessions.items()}
            if duration_s is not None and now - t0 >= duration_s:
                break
            if all(snap.status == "finished" for snap in snaps.values()):
                break
            if report is not None and now >= next_report:
                for hand, snap in snaps.items():
                    report(f"{hand:>5}: " + stats_line(now - t0, snap))
                next_report += interval_s
            time.sleep(0.05)
    except KeyboardInterrupt:
        pass
    finally:
        for session in sessions.values():
            if out is not None:
                session.stop_recording()
            session.stop()
    elapsed = time.monotonic() - t0
    results = {}
    for hand, session in sessions.items():
        snap = session.snapshot(traces=False)
        p = snap.pipeline
        results[hand] = LiveRunResult(elapsed, p.frames_in if p else 0, snap.gestures,
                                      p.latency_ms_p50 if p else 0.0, p.latency_ms_p99 if p else 0.0,
                                      p.frames_lost if p else 0, str(out) if out else None, snap.status)
    if out is not None:
        merge_hand_recordings(parts, out)
        for part in parts.values():
            part.unlink()
    if report is not None:
        for hand, r in results.items():
            report(f"done {hand}: {elapsed:.1f} s, {r.frames} frames, {len(r.gestures)} gestures, "
                   f"{r.frames_lost} frames lost" + (f", recorded to {out}" if out else ""))
    return results


def _with_hand(url: str, hand: str) -> str:
    """``url`` with ``hand=`` set, so the session's own device opens as the hand found here."""
    base, _, query = url.partition("?")
    params = [p for p in query.split("&") if p and not p.startswith("hand=")]
    return f"{base}?{'&'.join([*params, f'hand={hand}'])}"
