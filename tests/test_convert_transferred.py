"""A recording played as a device (replay://) streams like a glove, and `emoglove convert --topic
transferred` writes the recorded session's output hand (CSV, BVH): the live hand between gestures, each
transferred gesture where it played."""

from __future__ import annotations

import re
import socket
import threading
import time

import numpy as np
import pytest
from pythonosc.osc_bundle import OscBundle

from glove_io.recording import load_motion, read_recording
from realtime.playback import blend_weights, sample_motion
from tests import golden
from tests.cli_helpers import emoglove
from tests.pipeline_helpers import small_onnx_model


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    return small_onnx_model(tmp_path_factory.mktemp("model") / "small.onnx")


_cli = emoglove


@pytest.fixture(scope="module")
def session_file(tmp_path_factory):
    """A live session on the simulated glove (paced in real time, the shipped model), recorded."""
    out = tmp_path_factory.mktemp("session") / "session.mcap"
    done = _cli("run", "--device", "sim://?action=gripping&seed=1&rate=120", "--to", "sad",
                "--duration", "7", "--out", out)
    assert done.returncode == 0, done.stderr
    return out


def test_a_replay_device_streams_every_frame_of_the_recording(session_file, model_file):
    received = []
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 24)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    stop = threading.Event()

    def receive():
        while not stop.is_set():
            try:
                received.append(sock.recv(65536))  # parsed afterwards: keep up with speed=0
            except TimeoutError:
                continue

    thread = threading.Thread(target=receive, daemon=True)
    thread.start()
    try:
        done = _cli("run", "--device", f"replay://{session_file}?speed=0", "--to", "angry",
                    "--stream", f"vmc://127.0.0.1:{sock.getsockname()[1]}", "--model", model_file)
    finally:
        time.sleep(0.3)
        stop.set()
        thread.join()
        sock.close()
    assert done.returncode == 0, done.stderr
    frames = len(read_recording(session_file).motion)
    line = next(x for x in done.stdout.splitlines() if x.startswith("stream vmc://"))
    assert f"{frames} packets, {frames} frames, 0 send errors" in line
    assert len(received) == frames
    bundles = [OscBundle(data) for data in received]
    times = np.array([next(m for m in b if m.address == "/VMC/Ext/T").params[0] for b in bundles])
    assert np.allclose(np.diff(times), 1 / 120, atol=1e-4)  # the recording's own clock, frame by frame


@pytest.mark.parametrize("ext", ["csv", "bvh"])
def test_convert_topic_transferred_writes_the_played_output(session_file, tmp_path, ext):
    out = session_file
    recording = read_recording(out)
    assert recording.transferred
    dst = tmp_path / f"output.{ext}"
    done = _cli("convert", out, dst, "--topic", "transferred")
    assert done.returncode == 0, done.stderr
    assert re.search(rf"wrote .*output.{ext}: {len(recording.motion)} frames", done.stdout)
    written = load_motion(dst)
    live = recording.motion
    assert len(written) == len(live)
    flat, live_flat = written.flat, live.flat
    tol = 1e-3 if ext == "csv" else 2e-3
    inside = np.zeros(len(live), bool)
    played = 0
    for clip in recording.transferred.values():
        tau = live.times - clip.times[0]
        full = blend_weights(tau, clip.duration, 0.15) == 1.0  # the clip alone, not blended
        inside |= (tau >= 0) & (tau <= clip.duration)
        rebased = type(clip)(clip.times - clip.times[0], clip.angles, clip.left_hand)
        assert np.allclose(flat[full], sample_motion(rebased, tau[full]), atol=tol)
        played += full.sum()
    assert played > 100
    assert np.allclose(flat[~inside], live_flat[~inside], atol=tol)  # the live hand between gestures
    assert not np.allclose(flat[inside], live_flat[inside], atol=0.5)


def test_convert_topic_frames_is_the_default(session_file, tmp_path):
    out = session_file
    done = _cli("convert", out, tmp_path / "frames.csv")
    assert done.returncode == 0
    assert np.allclose(load_motion(tmp_path / "frames.csv").flat, read_recording(out).motion.flat, atol=1e-3)


def test_convert_topic_transferred_of_a_take_without_transfers_exits_2(tmp_path):
    sample = golden.recording_path(golden.SAMPLES[0])  # raw frames only
    done = _cli("convert", sample, tmp_path / "x.csv", "--topic", "transferred")
    assert done.returncode == 2 and "no transferred output" in done.stderr and sample.name in done.stderr
    done = _cli("convert", tmp_path / "x.csv", tmp_path / "y.csv", "--topic", "transferred")
    assert done.returncode == 2 and "x.csv" in done.stderr
