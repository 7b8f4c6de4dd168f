"""training.body: samples from BVH clips, a few StarGAN steps, ONNX export, and the evaluation's bookkeeping.

Training runs for a handful of steps on the trimmed fixture clips (the shipped model's full run is the
documented `emoglove body train`); the evaluation is exercised on the shared clips with a stand-in model
(identity generator), so its figures are checked without minutes of training.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from realtime.body.clips import BODY_EMOTIONS, load_dataset
from realtime.body.metrics import mean_joint_speed
from realtime.body.representation import body_joints
from realtime.body.transfer import BodyTransfer
from training.body import (
    BodyTrainConfig,
    build_samples,
    choose_k_per_content,
    evaluate_body,
    export_body_model,
    labelled_clips,
    train_body,
)

BANDAI = Path(__file__).parent / "fixtures" / "body" / "bandai"
SHARED = Path("/work/shared/datasets/bandai-namco-1-emotion")
TINY = BodyTrainConfig(window_lengths=(20,), stride=5, iterations=6, batch_size=4, g_channels=4,
                       g_res_blocks=1, d_channels=4, lambda_pair=10.0)


def test_samples_are_balanced_and_in_range() -> None:
    clips = labelled_clips(load_dataset(BANDAI))
    assert {c.emotion for c in clips} == set(BODY_EMOTIONS) and {c.content for c in clips} == {"walk"}
    table = choose_k_per_content(clips, TINY)
    assert set(table) == {"walk"} and TINY.k_range[0] <= table["walk"]["k"] <= TINY.k_range[1]
    data = build_samples(clips, 6, TINY)
    images, labels = data.images, data.labels
    assert images.shape[1:] == (3, 6, 42) and images.min() > -1e-6 and images.max() < 1 + 1e-6
    counts = np.bincount(labels, minlength=4)
    assert counts.min() == counts.max() > 0
    # Phase pairs: every sample has a partner in each emotion, of its own length, and itself in its own.
    assert (data.pairs >= 0).all()
    assert all(labels[data.pairs[i, e]] == e for i in range(0, len(labels), 7) for e in range(4))
    assert all(data.pairs[i, labels[i]] == i or np.array_equal(images[data.pairs[i, labels[i]]], images[i])
               for i in range(len(labels)))


def test_train_export_and_run_through_onnx(tmp_path: Path) -> None:
    from training.stargan import translate

    clips = load_dataset(BANDAI)
    model = train_body(clips, TINY, progress=False)
    assert model.log and all(np.isfinite(v) for v in model.log[-1].values())
    path = export_body_model(model, tmp_path / "body.onnx", TINY, ["walk"])
    note = (tmp_path / "body_ATTRIBUTION.md").read_text()
    assert "CC BY-NC 4.0" in note and "Bandai Namco Research" in note
    bt = BodyTransfer.from_onnx(path)
    assert bt.codec.joint_names == model.codec.joint_names and bt.emotions == BODY_EMOTIONS
    images = build_samples(labelled_clips(clips), model.codec.k, TINY, codec=model.codec).images
    cond = np.eye(4, dtype=np.float32)[np.arange(len(images[:8])) % 4]
    torch_out = translate(model.generator, images[:8], cond)
    np.testing.assert_allclose(bt.generator(images[:8], cond), torch_out, atol=1e-4)
    walk = next(c for c in clips if c.emotion == "neutral" and c.content == "walk")
    r = bt.transfer(walk.motion, "happy")
    assert r.motion.names == walk.motion.names and np.isfinite(r.positions).all()


class _IdentityModel:
    """Stand-in for a trained model: the identity generator over a codec fitted on the training clips."""

    def __init__(self, clips, config: BodyTrainConfig) -> None:
        self.codec = build_samples(clips, 8, config).codec
        self.seconds = 0.0

    def transfer(self, mode: str = "delta") -> BodyTransfer:
        return BodyTransfer(self.codec, lambda im, c: im, mode=mode)


@pytest.mark.skipif(not SHARED.is_dir(), reason="shared Bandai clips not present")
def test_evaluation_report_on_the_shared_clips() -> None:
    clips = load_dataset(SHARED)
    cfg = BodyTrainConfig(window_lengths=(30,), stride=15)
    report = evaluate_body(clips, cfg, contents=["walk", "bow"], progress=False,
                           train_fn=lambda cs: _IdentityModel(cs, cfg))
    walk = report["per_content"]["walk"]
    held = {c.emotion: c for c in clips if c.content == "walk"}
    j = body_joints(held["neutral"].motion)
    for e in BODY_EMOTIONS:
        assert walk["real_speed"][e] == pytest.approx(mean_joint_speed(held[e].positions[:, j], 1 / 30),
                                                      rel=1e-3)
    # The identity keeps the neutral input's speed (up to keyframing) whatever the target.
    speeds = list(walk["delta"]["transferred_speed"].values())
    assert max(speeds) - min(speeds) < 0.05 * walk["real_speed"]["neutral"]
    assert walk["real_order"] == ["angry", "happy", "neutral", "sad"]  # the paper's ordering, on real walks
    assert report["direction_agreement"]["of"] == 6 and set(report["modes"]) == {"delta", "posture", "raw"}
    assert 0.0 <= report["classifier"]["real_accuracy"] <= 1.0
    np.testing.assert_allclose(np.array(report["classifier"]["real_confusion"]).sum(axis=1), 1.0)
