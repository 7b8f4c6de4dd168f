"""MCAP recordings: what the writer puts in the file, what other MCAP readers see, and recovery of
files that were cut off (real files on disk, read back with our reader and with the mcap library's)."""

import json

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from glove_io.errors import BadRecording
from glove_io.frame import Frame
from glove_io.recording import RecordingWriter, read_recording
from glove_io.skeleton import CHANNEL_NAMES, JOINT_NAMES, PARENTS


class FakeClock:
    """Drives the writer's flush timer so chunk boundaries do not depend on the machine's speed."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _frame(i: int, rate: float = 120.0, left: bool = False) -> Frame:
    angles = np.sin(i / 10.0 + np.arange(81).reshape(27, 3)) * 40.0
    return Frame(angles, seq=i, device_time_us=round(i * 1e6 / rate), host_time_s=500.0 + i / rate,
                 left_hand=left)


def _write_session(path, n=240, clock=None, close=True):
    writer = RecordingWriter(path, "sim://?rate=120", {"take": 3, "performer": "ana"},
                             **({"clock": clock} if clock else {}))
    for i in range(n):
        if clock:
            clock.now += 1 / 120
        writer.write_frame(_frame(i))
        if i in (60, 180):
            writer.write_segment({"index": i // 120, "start_s": 500.0 + (i - 50) / 120,
                                  "end_s": 500.0 + i / 120, "emotion": "sad", "latency_ms": 2.5})
            for k in range(5):
                writer.write_transferred(_frame(k), i // 120, "sad", 0.8)
    writer.set_device_stats({"frames": n, "dropped": 2, "errors": 1, "reconnects": 0})
    if close:
        writer.close()
    return writer


def test_a_session_reads_back_with_frames_segments_output_and_metadata(tmp_path):
    path = tmp_path / "take.mcap"
    _write_session(path)
    rec = read_recording(path)
    assert not rec.truncated and rec.recovery_message() == ""
    m = rec.motion
    assert len(m) == 240
    np.testing.assert_array_equal(m.seq, np.arange(240))
    np.testing.assert_allclose(m.times, np.round(np.arange(240) * 1e6 / 120) * 1e-6, atol=1e-12)
    expected = np.stack([_frame(i).angles for i in range(240)])
    np.testing.assert_allclose(m.angles, expected, atol=5.1e-5)  # stored to 1e-4 degree
    assert m.meta["take"] == 3 and m.meta["performer"] == "ana"
    assert [s["index"] for s in rec.segments] == [0, 1] and rec.segments[1]["emotion"] == "sad"
    assert rec.segments[0]["latency_ms"] == 2.5
    assert sorted(rec.transferred) == [0, 1]
    assert len(rec.transferred[1]) == 5 and rec.transferred[1].meta["emotion"] == "sad"
    assert rec.transferred[1].meta["strength"] == 0.8
    assert rec.device_url == "sim://?rate=120"
    assert rec.device_stats == {"frames": 240, "dropped": 2, "errors": 1, "reconnects": 0}
    assert rec.app_version and rec.app_version != "source"
    skeleton = rec.metadata["emoglove.skeleton"]
    assert json.loads(skeleton["joint_names"]) == list(JOINT_NAMES)
    assert json.loads(skeleton["parents"]) == list(PARENTS)
    assert json.loads(skeleton["channel_names"]) == list(CHANNEL_NAMES)
    assert len(json.loads(skeleton["offsets_mm"])) == 27
    info = rec.metadata["emoglove.recording"]
    assert info["angle_unit"] == "degrees" and info["time_unit"] == "seconds"
    assert "Zrotation Xrotation Yrotation" in info["axis_convention"]


def test_other_mcap_readers_see_json_messages_that_match_their_json_schema(tmp_path):
    """What Foxglove needs: json messages on channels whose schema is a jsonschema."""
    path = tmp_path / "take.mcap"
    _write_session(path, n=70)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == {"/hand/frames", "/hand/segments", "/hand/transferred"}
        counts = summary.statistics.channel_message_counts
        assert counts[topics["/hand/frames"].id] == 70
        checked = 0
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            jsonschema.validate(json.loads(message.data), json.loads(schema.data))
            checked += 1
        assert checked == 70 + 1 + 5
        names = {m.name for m in reader.iter_metadata()}
        assert {"emoglove.recording", "emoglove.skeleton", "emoglove.device_stats"} <= names


def test_chunks_end_on_the_timer_so_an_open_file_is_readable_up_to_the_last_quarter_second(tmp_path):
    """Reading while the writer is still open is what a reader sees after SIGKILL: no footer."""
    clock = FakeClock()
    path = tmp_path / "live.mcap"
    writer = _write_session(path, n=600, clock=clock, close=False)  # 5 s at 120 Hz
    rec = read_recording(path)
    assert rec.truncated and "truncated" in rec.recovery.fault
    written_s = 599 / 120
    assert written_s - rec.motion.duration <= 0.25 + 1 / 120
    assert "recovered" in rec.recovery_message() and f"{len(rec.motion)} frames" in rec.recovery_message()
    writer.close()
    assert not read_recording(path).truncated


def test_a_cut_file_recovers_a_growing_prefix_and_never_fails_another_way(tmp_path):
    clock = FakeClock()
    whole = tmp_path / "whole.mcap"
    writer = _write_session(whole, n=360, clock=clock, close=False)
    writer.flush_interval_s = 0.1
    writer.close()
    data = whole.read_bytes()
    recovered = []
    cut = tmp_path / "cut.mcap"
    for size in np.linspace(0, len(data), 70).astype(int):
        cut.write_bytes(data[:size])
        try:
            rec = read_recording(cut)
        except BadRecording as exc:
            assert str(cut) in str(exc)
            assert ("byte" in str(exc))
            recovered.append(0)
            continue
        recovered.append(len(rec.motion))
        assert rec.truncated == (size < len(data))
        expected = np.stack([_frame(i).angles for i in range(len(rec.motion))])
        np.testing.assert_allclose(rec.motion.angles, expected, atol=5.1e-5)
    assert recovered == sorted(recovered) and recovered[-1] == 360 and recovered[len(recovered) // 2] > 100


def test_strict_reading_refuses_a_truncated_file(tmp_path):
    path = tmp_path / "live.mcap"
    writer = _write_session(path, n=300, clock=FakeClock(), close=False)
    with pytest.raises(BadRecording, match="truncated at byte"):
        read_recording(path, strict=True)
    writer.close()


def test_a_wrapping_32_bit_device_clock_keeps_time_increasing(tmp_path):
    path = tmp_path / "wrap.mcap"
    start = 2**32 - 20_000  # 20 ms before the wrap
    with RecordingWriter(path, "serial:///dev/ttyUSB0") as writer:
        for i in range(10):
            f = _frame(i)
            f.device_time_us = (start + i * 8_333) % 2**32
            writer.write_frame(f)
    times = read_recording(path).motion.times
    np.testing.assert_allclose(np.diff(times), 8.333e-3, atol=1e-9)


def test_the_host_clock_is_used_when_the_device_clock_stands_still(tmp_path):
    path = tmp_path / "host.mcap"
    with RecordingWriter(path, "hid://1234:5678") as writer:
        for i in range(10):
            f = _frame(i)
            f.device_time_us = 0
            writer.write_frame(f)
    np.testing.assert_allclose(read_recording(path).motion.times, np.arange(10) / 120, atol=1e-9)


def test_damaged_bytes_give_a_recovered_prefix_or_bad_recording_never_a_crash(tmp_path):
    whole = tmp_path / "whole.mcap"
    writer = _write_session(whole, n=240, clock=FakeClock(), close=False)
    writer.close()
    data = whole.read_bytes()
    damaged = tmp_path / "damaged.mcap"
    outcomes = set()
    for position in np.linspace(0, len(data) - 1, 80).astype(int):
        flipped = bytearray(data)
        flipped[position] ^= 0x5A
        damaged.write_bytes(flipped)
        try:
            rec = read_recording(damaged)
        except BadRecording as exc:
            assert str(damaged) in str(exc)
            outcomes.add("refused")
            continue
        assert len(rec.motion) <= 240
        outcomes.add("damaged" if rec.truncated else "intact")
    assert {"refused", "damaged"} <= outcomes
