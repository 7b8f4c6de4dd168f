"""Full-body StarGAN: data from BVH clips, k per content, training, ONNX export, leave-content-out evaluation.

Data (the Bandai-Namco subset, CC BY-NC 4.0): the seven emotion-labelled contents (walk, run, dash,
walk-back, walk-right, bow, bye; one take per emotion). The neutral-only contents are never trained on:
they are unseen neutral inputs. Each take is cut into windows of 24, 30 and 36 frames every 5 frames
(:func:`realtime.body.clips.cut_windows`; a take shorter than a window is one window), about 2000
windows; emotions are balanced by repeating windows of the rarer ones.

k: per content, the smallest k in 4..16 whose PCHIP reconstruction of its 30-frame windows is within
1 cm mean joint error (:func:`realtime.body.representation.choose_k`); the image height is the largest
of these over the training contents.

Generator and schedule: engineer E's generic :func:`training.stargan.train_stargan` with a small
configuration (16 generator channels, 2 residual blocks; 1200 critic steps, batch 16), seeded.

Evaluation (leave-content-out, as the paper holds whole motion types out): for each labelled content,
a model trained without it transfers the content's neutral take to every emotion. Figures per content:
mean joint speed of the real takes and of the transferred clips, whether each transferred clip moves
from the neutral input in the same direction as the real take (the acceptance test), whether the
speed ordering angry > happy > neutral > sad holds, and an emotion classifier (softmax regression on
speed, acceleration, range and posture features, trained on the real takes of the other contents)
judging the held-out real takes and the transferred clips.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from realtime.body.clips import (
    BODY_EMOTIONS,
    DATASET_ATTRIBUTION,
    BodyClip,
    cut_windows,
    load_dataset,
    window_starts,
)
from realtime.body.metrics import clip_features, mean_joint_speed
from realtime.body.representation import BodyCodec, body_joints, choose_k, keyframe_window
from realtime.body.transfer import DEFAULT_BODY_MODEL, BodyTransfer
from training.stargan import StarGANConfig

DEFAULT_DATASET = Path("/work/shared/datasets/bandai-namco-1-emotion")


@dataclass
class BodyTrainConfig:
    """Everything that decides the body model; stored in the model's metadata."""

    window_lengths: tuple[int, ...] = (24, 30, 36)
    stride: int = 5
    k_window: int = 30
    k_range: tuple[int, int] = (4, 16)
    k_tolerance: float = 1.0  # file units (cm): mean joint error of the keyframe reconstruction
    g_channels: int = 16
    g_res_blocks: int = 2
    d_channels: int = 32
    iterations: int = 1200
    batch_size: int = 16
    seed: int = 0
    threads: int = 1  # one thread: on two shared cores a second torch thread mostly waits (8x slower here)

    def stargan(self, image_shape: tuple[int, int, int], n_labels: int) -> StarGANConfig:
        return StarGANConfig(image_shape=image_shape, n_labels=n_labels, g_channels=self.g_channels,
                             g_res_blocks=self.g_res_blocks, d_channels=self.d_channels,
                             iterations=self.iterations, batch_size=self.batch_size, seed=self.seed,
                             threads=self.threads, log_every=100)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class BodyModel:
    """A trained body generator with its codec; ``transfer`` is a :class:`BodyTransfer` over torch."""

    generator: object
    codec: BodyCodec
    k_table: dict[str, dict]
    log: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    n_samples: int = 0

    def transfer(self) -> BodyTransfer:
        from training.stargan import translate

        return BodyTransfer(self.codec, lambda im, c: translate(self.generator, im, c), BODY_EMOTIONS)


def labelled_clips(clips: Sequence[BodyClip]) -> list[BodyClip]:
    """Clips of the contents that have all four emotions (the training contents)."""
    by_content: dict[str, set] = {}
    for c in clips:
        by_content.setdefault(c.content, set()).add(c.emotion)
    return [c for c in clips if by_content[c.content] >= set(BODY_EMOTIONS)]


def choose_k_per_content(clips: Sequence[BodyClip], config: BodyTrainConfig) -> dict[str, dict]:
    """{content: {"k": chosen, "errors": {k: mean cm}}} on each content's ``k_window``-frame windows."""
    joints = body_joints(clips[0].motion)
    table = {}
    for content in sorted({c.content for c in clips}):
        windows = [c.positions[a:b][:, joints] for c in clips if c.content == content
                   for a, b in window_starts(c.n_frames, config.k_window, 10)]
        k, curve = choose_k(windows, clips[0].frame_time, range(config.k_range[0], config.k_range[1] + 1),
                            config.k_tolerance)
        table[content] = {"k": k, "errors": {str(kk): round(v, 3) for kk, v in curve.items()}}
    return table


def build_samples(clips: Sequence[BodyClip], k: int, config: BodyTrainConfig,
                  codec: BodyCodec | None = None) -> tuple[np.ndarray, np.ndarray, BodyCodec]:
    """(images (N, 3, k, 2J), labels (N,), codec) from every window of every clip, emotions balanced."""
    joints = body_joints(clips[0].motion)
    names = [clips[0].motion.names[j] for j in joints]
    windows, labels = [], []
    for c in clips:
        if [c.motion.names[j] for j in joints] != names:
            raise ValueError(f"{c.name}: skeleton differs from {clips[0].name}")
        for a, b in cut_windows(c, config.window_lengths, config.stride):
            windows.append(keyframe_window(c.positions[a:b, joints], c.frame_time, k))
            labels.append(BODY_EMOTIONS.index(c.emotion))
    if codec is None:
        codec = BodyCodec.fit(names, windows, clips[0].frame_time)
    images = np.stack([codec.encode(w) for w in windows])
    labels_arr = np.array(labels)
    # Balance: repeat each emotion's windows up to the largest emotion's count (seeded).
    rng = np.random.default_rng(config.seed)
    counts = np.bincount(labels_arr, minlength=len(BODY_EMOTIONS))
    idx = []
    for e in range(len(BODY_EMOTIONS)):
        own = np.flatnonzero(labels_arr == e)
        if len(own):
            idx.append(np.concatenate([own, rng.choice(own, counts.max() - len(own))]))
    order = np.concatenate(idx)
    return images[order], labels_arr[order], codec


def train_body(clips: Sequence[BodyClip], config: BodyTrainConfig, progress: bool = True) -> BodyModel:
    """Train the body StarGAN on ``clips`` (the labelled ones are used; see the module docstring)."""
    from training.stargan import train_stargan

    train = labelled_clips(clips)
    if not train:
        raise ValueError("no content has all four emotions")
    k_table = choose_k_per_content(train, config)
    k = max(v["k"] for v in k_table.values())
    images, labels, codec = build_samples(train, k, config)
    result = train_stargan(images, labels, config.stargan(codec.image_shape, len(BODY_EMOTIONS)),
                           progress=progress)
    return BodyModel(result.generator, codec, k_table, result.log, result.seconds, len(images))


def export_body_model(model: BodyModel, path: str | Path, config: BodyTrainConfig,
                      contents: Sequence[str]) -> Path:
    """ONNX with the codec and training facts in its metadata, plus the data's attribution note."""
    from training.export import export_onnx

    path = Path(path)
    meta = {"emotions": list(BODY_EMOTIONS), "codec": model.codec.to_dict(), "version": 1,
            "kind": "body", "training": {"config": config.to_dict(), "contents": list(contents),
                                         "k_per_content": {c: v["k"] for c, v in model.k_table.items()},
                                         "samples": model.n_samples, "seconds": round(model.seconds, 1)},
            "data_attribution": DATASET_ATTRIBUTION}
    export_onnx(model.generator, path, meta)
    write_attribution(path.with_name(path.stem + "_ATTRIBUTION.md"), contents)
    return path


def write_attribution(path: Path, contents: Sequence[str]) -> Path:
    path.write_text(
        "# Attribution for the body model\n\n"
        f"`{path.name.replace('_ATTRIBUTION.md', '.onnx')}` was trained on motion from the "
        "Bandai-Namco-Research-Motiondataset (dataset 1) by Bandai Namco Research Inc.\n"
        f"(contents: {', '.join(contents)}; styles: normal, angry, happy, sad).\n\n"
        "The data is licensed under Creative Commons Attribution-NonCommercial 4.0 International\n"
        "(CC BY-NC 4.0, https://creativecommons.org/licenses/by-nc/4.0/). The model is a work derived from\n"
        "it: keep this attribution with it, and do not use it commercially.\n"
        "Source: https://github.com/BandaiNamcoResearchInc/Bandai-Namco-Research-Motiondataset\n"
    )
    return path


# --- evaluation ---------------------------------------------------------------------------------
def _speed(clip_positions: np.ndarray, joints: list[int], frame_time: float) -> float:
    return mean_joint_speed(clip_positions[:, joints], frame_time)


def evaluate_body(
    clips: Sequence[BodyClip],
    config: BodyTrainConfig,
    contents: Sequence[str] | None = None,
    train_fn: Callable[[Sequence[BodyClip]], BodyModel] | None = None,
    progress: bool = True,
) -> dict:
    """Leave-content-out evaluation (module docstring); returns a JSON-ready report."""
    from training.classifiers import SoftmaxClassifier, confusion_matrix

    train_fn = train_fn or (lambda cs: train_body(cs, config, progress=progress))
    labelled = labelled_clips(clips)
    contents = list(contents or sorted({c.content for c in labelled}))
    joints = body_joints(labelled[0].motion)
    ft = labelled[0].frame_time
    per_content, agree, total = {}, 0, 0
    truth_real, pred_real, truth_tr, pred_tr, truth_id, pred_id = [], [], [], [], [], []
    t0 = time.perf_counter()
    for content in contents:
        train = [c for c in labelled if c.content != content]
        held = {c.emotion: c for c in labelled if c.content == content}
        model = train_fn(train)
        bt = model.transfer()
        neutral = held["neutral"]
        real_speed = {e: _speed(held[e].positions, joints, ft) for e in BODY_EMOTIONS}
        outputs = {e: bt.transfer(neutral.motion, e) for e in BODY_EMOTIONS}
        tr_speed = {e: _speed(outputs[e].positions, joints, ft) for e in BODY_EMOTIONS}
        directions = {}
        for e in BODY_EMOTIONS:
            if e == "neutral":
                continue
            real_dir = np.sign(real_speed[e] - real_speed["neutral"])
            tr_dir = np.sign(tr_speed[e] - tr_speed["neutral"])
            directions[e] = {"real": int(real_dir), "transferred": int(tr_dir),
                             "agree": bool(real_dir == tr_dir)}
            agree += int(real_dir == tr_dir)
            total += 1
        # Classifier trained on the real takes of the other contents only.
        x, y = [], []
        for c in train:
            f = clip_features(c.positions[:, joints], ft)
            x.append(f)
            y += [c.emotion] * len(f)
        clf = SoftmaxClassifier(BODY_EMOTIONS, l2=1e-1).fit(np.concatenate(x), y)

        def judge(positions: np.ndarray, clf: SoftmaxClassifier = clf) -> str:
            p = clf.predict_proba(clip_features(positions[:, joints], ft)).mean(axis=0)
            return BODY_EMOTIONS[int(np.argmax(p))]

        judged = {}
        for e in BODY_EMOTIONS:
            judged[e] = {"real": judge(held[e].positions), "transferred": judge(outputs[e].positions)}
            truth_real.append(e)
            pred_real.append(judged[e]["real"])
            truth_tr.append(e)
            pred_tr.append(judged[e]["transferred"])
            truth_id.append(e)
            pred_id.append(judge(neutral.positions))
        order = lambda s: [e for e, _ in sorted(s.items(), key=lambda kv: -kv[1])]  # noqa: E731
        per_content[content] = {
            "k": model.codec.k, "train_seconds": round(model.seconds, 1),
            "neutral_frames": neutral.n_frames,
            "real_speed": {e: round(v, 2) for e, v in real_speed.items()},
            "transferred_speed": {e: round(v, 2) for e, v in tr_speed.items()},
            "transferred_frames": {e: len(o.positions) for e, o in outputs.items()},
            "skeleton_fit_error": {e: round(o.skeleton_fit_error, 3) for e, o in outputs.items()},
            "direction": directions,
            "real_order": order(real_speed), "transferred_order": order(tr_speed),
            "judged": judged,
        }
        if progress:
            print(f"[body evaluate] {content}: real {per_content[content]['real_speed']} "
                  f"transferred {per_content[content]['transferred_speed']}", flush=True)
    paper_order = list(BODY_EMOTIONS)  # angry > happy > neutral > sad, the paper's §4.2.3 ordering

    def ordering_stats(key: str) -> dict:
        orders = [v[key] for v in per_content.values()]
        return {"full_order_matches": sum(o == paper_order for o in orders),
                "angry_fastest": sum(o[0] == "angry" for o in orders),
                "sad_slowest": sum(o[-1] == "sad" for o in orders), "of": len(orders)}

    def acc(t: list[str], p: list[str]) -> float:
        return round(float(np.mean([a == b for a, b in zip(t, p, strict=True)])), 3)

    return {
        "protocol": "leave-content-out; input = held-out content's neutral take",
        "contents": contents,
        "direction_agreement": {"agree": agree, "of": total, "fraction": round(agree / max(total, 1), 3)},
        "speed_ordering": {"real": ordering_stats("real_order"),
                           "transferred": ordering_stats("transferred_order")},
        "classifier": {
            "real_accuracy": acc(truth_real, pred_real),
            "transferred_accuracy": acc(truth_tr, pred_tr),
            "identity_accuracy": acc(truth_id, pred_id),
            "real_confusion": confusion_matrix(truth_real, pred_real, BODY_EMOTIONS).tolist(),
            "transferred_confusion": confusion_matrix(truth_tr, pred_tr, BODY_EMOTIONS).tolist(),
            "classes": list(BODY_EMOTIONS),
        },
        "per_content": per_content,
        "config": config.to_dict(),
        "seconds": round(time.perf_counter() - t0, 1),
    }


def train_and_export(dataset: str | Path = DEFAULT_DATASET, out: str | Path = DEFAULT_BODY_MODEL,
                     config: BodyTrainConfig | None = None, progress: bool = True) -> tuple[Path, BodyModel]:
    """The shipped model: trained on every labelled content, exported to ``out``."""
    config = config or BodyTrainConfig()
    clips = load_dataset(dataset)
    model = train_body(clips, config, progress=progress)
    contents = sorted({c.content for c in labelled_clips(clips)})
    path = export_body_model(model, out, config, contents)
    log_path = Path(out).with_suffix(".train.json")
    log_path.write_text(json.dumps({"k_table": model.k_table, "log": model.log,
                                    "seconds": model.seconds}, indent=1))
    return path, model
