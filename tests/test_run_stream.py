"""`emoglove run --stream`: the CLI streaming the simulated glove to a VMC receiver (python-osc's own UDP
server and dispatcher on loopback) and to LSL at once; a target that cannot be opened exits 2."""

from __future__ import annotations

import re
import threading
import uuid

import pytest
from pythonosc.dispatcher import Dispatcher
from pythonosc.osc_server import BlockingOSCUDPServer

from realtime.outputs.humanoid import bone_names
from tests.cli_helpers import emoglove
from tests.pipeline_helpers import small_onnx_model


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    return small_onnx_model(tmp_path_factory.mktemp("model") / "small.onnx")


_cli = emoglove


def test_run_streams_every_frame_to_a_vmc_receiver_and_lsl(model_file):
    bundles, bones = [], set()
    dispatcher = Dispatcher()
    dispatcher.map("/VMC/Ext/T", lambda _address, t: bundles.append(t))
    dispatcher.map("/VMC/Ext/Bone/Pos", lambda _address, name, *values: bones.add(name))
    server = BlockingOSCUDPServer(("127.0.0.1", 0), dispatcher)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    port = server.server_address[1]
    try:
        done = _cli("run", "--device", "sim://?rate=120&seed=3", "--to", "angry", "--duration", "4",
                    "--stream", f"vmc://127.0.0.1:{port}", "--stream", f"lsl://emoglove-test-{uuid.uuid4().hex[:8]}",
                    "--model", model_file)
    finally:
        server.shutdown()
        thread.join()
        server.server_close()
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    vmc = next(line for line in lines if line.startswith("stream vmc://"))
    lsl = next(line for line in lines if line.startswith("stream lsl://"))
    frames = int(re.search(r"(\d+) frames", lines[-3]).group(1))  # the run's own summary line
    assert lines[-3].startswith("done:") and 400 < frames < 560  # ~4 s at 120 Hz
    assert f"{frames} packets, {frames} frames, 0 send errors" in vmc
    assert f"{frames} frames, 0 send errors" in lsl
    assert len(bundles) == frames and bones == set(bone_names(False))


@pytest.mark.parametrize("url, needle", [
    ("vmc://no-such-host.invalid:39541", "no-such-host.invalid"),
    ("udp://127.0.0.1:39541", "udp"),
    ("vmc://127.0.0.1:39541?hand=both", "hand"),
])
def test_run_with_a_stream_target_that_cannot_be_opened_exits_2(url, needle, model_file):
    done = _cli("run", "--device", "sim://", "--to", "sad", "--duration", "1", "--stream", url,
                "--model", model_file)
    assert done.returncode == 2 and needle in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
