"""`emoglove record` on the simulated glove, killed, interrupted, or pointed at a missing device
(real subprocesses, real signals, real files)."""

import os
import re
import signal
import subprocess
import sys
import time

import numpy as np

from glove_io.recording import load_motion, read_recording

SIM = "sim://?rate=120&seed=3"
STATUS = re.compile(r"^\s*(\d+\.\d) s\s+(\d+) frames")


def _start_record(out, *extra):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "emoglove", "record", "--device", SIM, "--out", str(out),
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_for_status(proc, at_least_s):
    """Read the recorder's status lines until it says it has written ``at_least_s`` seconds."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            raise AssertionError(f"recorder ended early: rc={proc.wait()}")
        match = STATUS.match(line)
        if match and float(match.group(1)) >= at_least_s:
            return float(match.group(1)), int(match.group(2))
    raise AssertionError("no status line")


def test_sigkill_loses_at_most_half_a_second_and_the_file_converts(tmp_path):
    out = tmp_path / "killed.mcap"
    proc = _start_record(out)
    try:
        claimed_s, claimed_frames = _wait_for_status(proc, 3.0)
        time.sleep(0.2)  # away from the report, which follows a flush; the chunk in progress is at risk
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    rec = read_recording(out)
    assert rec.truncated
    # it had written claimed_s + 0.2 s when killed (or a little less on a loaded machine)
    assert rec.motion.duration >= claimed_s + 0.2 - 0.5, rec.recovery_message()
    assert len(rec.motion) >= claimed_frames + 24 - 60  # 0.2 s and 0.5 s at 120 Hz

    csv = tmp_path / "killed.csv"
    done = subprocess.run([sys.executable, "-m", "emoglove", "convert", str(out), str(csv)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "warning" in done.stderr and "recovered" in done.stderr and "Traceback" not in done.stderr
    converted = load_motion(csv)
    assert len(converted) == len(rec.motion)
    assert abs(converted.duration - rec.motion.duration) < 1e-5
    np.testing.assert_allclose(converted.angles, rec.motion.angles, atol=1e-4)


def test_ctrl_c_closes_the_file_cleanly_and_prints_a_summary(tmp_path):
    out = tmp_path / "interrupted.mcap"
    proc = _start_record(out)
    try:
        _wait_for_status(proc, 1.0)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr
    assert f"wrote {out}" in stdout and "dropped 0" in stdout
    rec = read_recording(out)
    assert not rec.truncated and len(rec.motion) > 100
    assert rec.device_url == SIM and rec.device_stats["frames"] >= len(rec.motion)


def test_duration_stops_the_recording(tmp_path):
    out = tmp_path / "short.mcap"
    command = [sys.executable, "-m", "emoglove", "record", "--device", SIM + "&realtime=0",
               "--out", str(out), "--duration", "0.5"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "duration reached" in done.stdout
    assert not read_recording(out).truncated


def test_a_device_that_cannot_be_opened_exits_2_naming_it(tmp_path):
    out = tmp_path / "never.mcap"
    done = subprocess.run([sys.executable, "-m", "emoglove", "record", "--device",
                           f"serial://{tmp_path}/ttyNOPE", "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "ttyNOPE" in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
