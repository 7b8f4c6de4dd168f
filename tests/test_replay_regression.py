"""Regression: the sample sessions in recordings/ through the whole live pipeline (replay) and the
whole-file transfer (``emoglove transfer``) against their golden files, and proof that the comparison
notices a changed segmenter or model.

The machinery tests make golden files in a temporary folder from a small random model in the shipped
format (so they run whatever the shipped model is); ``test_samples_match_the_golden_files`` checks the
committed golden files with the shipped model.
"""

import shutil

import numpy as np
import onnx
import pytest

from realtime.segmenter import SegmenterConfig
from realtime.transfer import DEFAULT_MODEL, EmotionTransfer
from tests import golden
from tests.pipeline_helpers import small_onnx_model


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """Sample recordings copied to a temp folder, golden files made there with the small model."""
    root = tmp_path_factory.mktemp("recordings")
    for sample in golden.SAMPLES:
        shutil.copy(golden.recording_path(sample), root)
    model = small_onnx_model(root / "small.onnx")
    transfer = EmotionTransfer(model)
    sha = golden.sha256(model)
    for sample in golden.SAMPLES:
        result = golden.replay_sample(sample, transfer, root)
        transferred = golden.transfer_sample(sample, transfer, root)
        summary, arrays = golden.golden_of(sample, result, transferred, sha, root)
        golden.write_golden(sample, summary, arrays, root / "golden")
    return root, model, transfer, sha


def test_sample_sessions_are_small_different_and_have_rests():
    from glove_io.recording import read_recording

    performers, actions = set(), set()
    for sample in golden.SAMPLES:
        path = golden.recording_path(sample)
        assert path.stat().st_size < 1_000_000
        rec = read_recording(path)
        truth = rec.motion.meta["truth"]
        assert len(truth) == len(sample.actions) and truth[0]["start_s"] >= 1.0  # a rest first
        performers.add(sample.performer)
        actions |= set(sample.actions)
    assert len(performers) == len(golden.SAMPLES) and len(actions) >= 6


@pytest.mark.parametrize("sample", golden.SAMPLES, ids=lambda s: s.name)
def test_a_replay_finds_the_sessions_gestures(sample):
    from glove_io.recording import read_recording
    from tests.pipeline_helpers import TableOneStandIn

    truth = read_recording(golden.recording_path(sample)).motion.meta["truth"]
    result = golden.replay_sample(sample, TableOneStandIn())
    assert len(result.gestures) == len(truth)
    for g, t in zip(result.gestures, truth, strict=True):
        assert abs(g.segment.start_s - t["start_s"]) < 0.25 and abs(g.segment.end_s - t["end_s"]) < 0.25


@pytest.mark.parametrize("sample", golden.SAMPLES, ids=lambda s: s.name)
def test_a_replay_matches_golden_files_made_from_the_same_model(workspace, sample):
    root, _, transfer, sha = workspace
    assert golden.check_sample(sample, transfer, sha, root, root / "golden") == []


def test_the_replay_does_not_depend_on_how_frames_are_delivered(workspace):
    """Blocks of 12 frames (a 120 Hz device read every 0.1 s) give what one-second blocks give."""
    root, _, transfer, sha = workspace
    sample = golden.SAMPLES[0]
    assert golden.check_sample(sample, transfer, sha, root, root / "golden", block=12) == []


def test_a_changed_segmenter_fails_the_comparison_visibly(workspace):
    root, _, transfer, sha = workspace
    sample = golden.SAMPLES[1]
    retuned = SegmenterConfig(boundary_threshold_deg_s=1.5)  # boundaries placed where motion is larger
    diffs = golden.check_sample(sample, transfer, sha, root, root / "golden", segmenter=retuned)
    assert any(d.startswith("segmenter settings differ") for d in diffs)
    assert any(d.startswith("gesture") and "start_frame" in d for d in diffs), diffs


def test_a_changed_model_fails_the_comparison_visibly(workspace, tmp_path):
    root, model_path, _, _ = workspace
    model = onnx.load(str(model_path))
    rng = np.random.default_rng(0)
    for weight in model.graph.initializer:  # every weight moved by 10 % of itself, at random
        if weight.data_type == onnx.TensorProto.FLOAT and np.prod(weight.dims) > 1:
            values = onnx.numpy_helper.to_array(weight)
            values = values * (1.0 + 0.1 * rng.standard_normal(values.shape))
            weight.CopyFrom(onnx.numpy_helper.from_array(values.astype(np.float32), weight.name))
    perturbed = tmp_path / "perturbed.onnx"
    onnx.save(model, str(perturbed))
    sample = golden.SAMPLES[0]
    diffs = golden.check_sample(sample, EmotionTransfer(perturbed), golden.sha256(perturbed), root,
                                root / "golden")
    assert any(d.startswith("model_sha256") for d in diffs)
    assert any(d.startswith("gesture") and ("angles differ" in d or "output_" in d) for d in diffs), diffs
    assert any(d.startswith("transfer:") for d in diffs), diffs  # the whole-file transfer noticed it too


def test_the_golden_command_regenerates_and_checks(workspace):
    root, model, _, _ = workspace
    assert golden.main(["--check", "--model", str(model), "--root", str(root)]) == 0
    (root / "golden" / f"{golden.SAMPLES[2].name}.json").write_text(
        (root / "golden" / f"{golden.SAMPLES[2].name}.json").read_text().replace('"frames": ', '"frames": 1'))
    assert golden.main(["--check", "--model", str(model), "--root", str(root)]) == 1
    assert golden.main(["--regenerate", "--model", str(model), "--root", str(root)]) == 0
    assert golden.main(["--check", "--model", str(model), "--root", str(root)]) == 0


def test_samples_match_the_golden_files():
    """The committed golden files with the shipped model (python -m tests.golden --regenerate)."""
    if not DEFAULT_MODEL.is_file():
        pytest.skip(f"shipped model {DEFAULT_MODEL} not there yet")
    transfer = EmotionTransfer()
    sha = golden.sha256(DEFAULT_MODEL)
    for sample in golden.SAMPLES:
        assert golden.check_sample(sample, transfer, sha) == [], sample.name
