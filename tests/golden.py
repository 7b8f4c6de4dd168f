"""Regression: the sample sessions in ``recordings/`` and their golden outputs, live and offline.

Each sample session is replayed through the whole pipeline (segmenter -> keyframes -> motion image ->
ONNX -> reconstruction -> playback) as fast as possible, and the result is compared with its golden file:
the gestures found (frame indices and reason exactly, times within ``TOLERANCE_S``), the transferred
output of every gesture (frame count exactly, duration within ``TOLERANCE_S``, every angle within
``TOLERANCE_DEG``), and the model and recording the golden file was made from (their SHA-256). The same
session also goes through the whole-file transfer (``emoglove transfer``: ``realtime.offline.transfer_file``
into an MCAP file, read back), and its output (frame count, duration, each gesture's span in the input and
the output, every angle) is compared the same way.

Regenerate after an intended change (a new model, a retuned segmenter)::

    python -m tests.golden --regenerate              # golden outputs from the shipped model
    python -m tests.golden --regenerate --recordings # also re-simulate the sample sessions
    python -m tests.golden --check                   # compare; exit 1 and list what differs
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glove_io.motion import HandMotion
from realtime.headless import ReplayResult, replay_recording
from realtime.pipeline import LIVE_MODEL_THREADS
from realtime.segmenter import SegmenterConfig

ROOT = Path(__file__).resolve().parents[1] / "recordings"
GOLDEN_DIR = ROOT / "golden"
TOLERANCE_DEG = 0.05  # ONNX on another CPU may round differently; far below anything visible
TOLERANCE_S = 0.001
FORMAT = "emoglove-golden-2"  # 2: with the whole-file transfer


@dataclass(frozen=True)
class Sample:
    """A sample session: neutral performances of three actions by one performer, rests between."""

    name: str
    actions: tuple[str, ...]
    performer: int
    seed: int
    target: str  # the emotion its golden output is transferred to
    strength: float = 1.0
    emotion: str = "neutral"  # how it was performed


SAMPLES: tuple[Sample, ...] = (
    Sample("p0_grip_point_pat", ("gripping", "pointing", "patting"), performer=0, seed=11, target="angry"),
    Sample("p3_crawl_push_mouse", ("crawling", "pushing", "hand_on_mouse"), performer=3, seed=12,
           target="sad"),
    Sample("p5_impatient_grip_push", ("impatient", "gripping", "pushing"), performer=5, seed=13,
           target="fearful", strength=0.8),
)


def recording_path(sample: Sample, root: Path = ROOT) -> Path:
    return root / f"{sample.name}.mcap"


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def simulate_recordings(root: Path = ROOT) -> list[Path]:
    """Write the sample sessions (deterministic: glove_io.synth with fixed seeds) as MCAP."""
    from glove_io.recording import save_motion
    from glove_io.synth import generate_session

    root.mkdir(parents=True, exist_ok=True)
    paths = []
    for s in SAMPLES:
        motion, truths = generate_session(list(s.actions), s.emotion, s.performer, s.seed)
        motion.meta["truth"] = [{"start_s": t.start_s, "end_s": t.end_s, "action": t.action} for t in truths]
        path = recording_path(s, root)
        save_motion(path, motion)
        paths.append(path)
    return paths


def replay_sample(sample: Sample, transfer, root: Path = ROOT, segmenter: SegmenterConfig | None = None,
                  block: int | None = None) -> ReplayResult:
    kwargs = {} if block is None else {"block": block}
    return replay_recording(recording_path(sample, root), transfer, sample.target, sample.strength,
                            segmenter, **kwargs)


def transfer_sample(sample: Sample, transfer, root: Path = ROOT) -> HandMotion:
    """The sample session through the whole-file transfer (what ``emoglove transfer`` writes), read back."""
    from glove_io.recording import load_motion
    from realtime.offline import transfer_file

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / f"{sample.name}.mcap"
        summary = transfer_file(recording_path(sample, root), out, sample.target, sample.strength, transfer)
        motion = load_motion(out)
    motion.meta["segments"] = summary.meta["segments"]
    return motion


def golden_of(sample: Sample, result: ReplayResult, transferred: HandMotion, model_sha: str,
              root: Path = ROOT) -> tuple[dict, dict[str, np.ndarray]]:
    """The golden record of one replay and one whole-file transfer: a JSON-able summary and the output
    angles (centidegrees)."""
    gestures, arrays = [], {}
    for g in result.gestures:
        out = g.output
        seg = g.segment
        gestures.append({"index": seg.index, "start_frame": seg.start_frame, "end_frame": seg.end_frame,
                         "start_s": seg.start_s, "end_s": seg.end_s, "reason": seg.reason,
                         "output_frames": len(out), "output_duration_s": out.duration})
        arrays[f"gesture_{seg.index}"] = np.round(out.flat * 100.0).astype(np.int32)
    summary = {"format": FORMAT, "recording": recording_path(sample, root).name,
               "recording_sha256": sha256(recording_path(sample, root)), "model_sha256": model_sha,
               "emotion": sample.target, "strength": sample.strength,
               "segmenter": result.segmenter.as_dict(), "frames": len(result.motion),
               "tolerance_deg": TOLERANCE_DEG, "tolerance_s": TOLERANCE_S, "gestures": gestures,
               "transfer": {"frames": len(transferred), "duration_s": transferred.duration,
                            "segments": transferred.meta["segments"]}}
    arrays["transfer"] = np.round(transferred.flat * 100.0).astype(np.int32)
    return summary, arrays


def write_golden(sample: Sample, summary: dict, arrays: dict[str, np.ndarray], golden_dir: Path) -> None:
    golden_dir.mkdir(parents=True, exist_ok=True)
    (golden_dir / f"{sample.name}.json").write_text(json.dumps(summary, indent=1) + "\n")
    np.savez_compressed(golden_dir / f"{sample.name}.npz", **arrays)


def read_golden(sample: Sample, golden_dir: Path = GOLDEN_DIR) -> tuple[dict, dict[str, np.ndarray]]:
    summary = json.loads((golden_dir / f"{sample.name}.json").read_text())
    with np.load(golden_dir / f"{sample.name}.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return summary, arrays


def compare(summary: dict, arrays: dict[str, np.ndarray], golden: dict,
            golden_arrays: dict[str, np.ndarray]) -> list[str]:
    """What differs between a replay and its golden record (empty when it matches)."""
    diffs = []
    for key in ("recording_sha256", "model_sha256"):
        if summary[key] != golden[key]:
            diffs.append(f"{key} {summary[key][:12]} != golden {golden[key][:12]}")
    changed = {k: (v, golden["segmenter"].get(k)) for k, v in summary["segmenter"].items()
               if golden["segmenter"].get(k) != v}
    if changed:
        diffs.append("segmenter settings differ: " + ", ".join(f"{k} {a} != golden {b}"
                                                              for k, (a, b) in changed.items()))
    if summary["frames"] != golden["frames"]:
        diffs.append(f"frames {summary['frames']} != golden {golden['frames']}")
    got, want = summary["gestures"], golden["gestures"]
    if len(got) != len(want):
        spans = [[(round(g["start_s"], 3), round(g["end_s"], 3)) for g in x] for x in (got, want)]
        diffs.append(f"{len(got)} gestures found != golden {len(want)}: {spans[0]} vs golden {spans[1]}")
        return diffs
    tol_s, tol_deg = golden["tolerance_s"], golden["tolerance_deg"]
    diffs += _compare_transfer(summary["transfer"], arrays["transfer"], golden.get("transfer"),
                               golden_arrays.get("transfer"), tol_s, tol_deg)
    for g, w in zip(got, want, strict=True):
        i = w["index"]
        for key in ("start_frame", "end_frame", "reason", "output_frames"):
            if g[key] != w[key]:
                diffs.append(f"gesture {i}: {key} {g[key]} != golden {w[key]}")
        for key in ("start_s", "end_s", "output_duration_s"):
            if abs(g[key] - w[key]) > tol_s:
                diffs.append(f"gesture {i}: {key} {g[key]:.4f} != golden {w[key]:.4f} (tolerance {tol_s} s)")
        a, b = arrays[f"gesture_{i}"], golden_arrays[f"gesture_{i}"]
        if a.shape == b.shape:
            worst = float(np.abs(a.astype(np.int64) - b).max()) / 100.0 if a.size else 0.0
            if worst > tol_deg:
                diffs.append(f"gesture {i}: output angles differ by up to {worst:.3f} deg "
                             f"(tolerance {tol_deg} deg)")
    return diffs


def _compare_transfer(got: dict, angles: np.ndarray, want: dict | None, want_angles: np.ndarray | None,
                      tol_s: float, tol_deg: float) -> list[str]:
    """What differs between a whole-file transfer and its golden record."""
    if want is None or want_angles is None:
        return ["transfer: no golden whole-file transfer (regenerate the golden files)"]
    if got["frames"] != want["frames"]:
        return [f"transfer: frames {got['frames']} != golden {want['frames']}"]
    diffs = []
    if abs(got["duration_s"] - want["duration_s"]) > tol_s:
        diffs.append(f"transfer: duration {got['duration_s']:.4f} != golden {want['duration_s']:.4f} s")
    if len(got["segments"]) != len(want["segments"]):
        diffs.append(f"transfer: {len(got['segments'])} gestures != golden {len(want['segments'])}")
    else:
        for g, w in zip(got["segments"], want["segments"], strict=True):
            worst = max(abs(g[k] - w[k]) for k in w if k.endswith("_s"))
            if worst > tol_s:
                diffs.append(f"transfer: gesture {w['index']} span differs by up to {worst:.4f} s")
    worst = float(np.abs(angles.astype(np.int64) - want_angles).max()) / 100.0 if angles.size else 0.0
    if worst > tol_deg:
        diffs.append(f"transfer: output angles differ by up to {worst:.3f} deg (tolerance {tol_deg} deg)")
    return diffs


def check_sample(sample: Sample, transfer, model_sha: str, root: Path = ROOT, golden_dir: Path = GOLDEN_DIR,
                 segmenter: SegmenterConfig | None = None, block: int | None = None) -> list[str]:
    """Replay and transfer one sample and compare them with its golden files; the list of differences."""
    result = replay_sample(sample, transfer, root, segmenter, block)
    summary, arrays = golden_of(sample, result, transfer_sample(sample, transfer, root), model_sha, root)
    golden, golden_arrays = read_golden(sample, golden_dir)
    return compare(summary, arrays, golden, golden_arrays)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.golden", description=__doc__.split("\n\n")[0])
    parser.add_argument("--regenerate", action="store_true", help="rewrite the golden outputs")
    parser.add_argument("--recordings", action="store_true", help="with --regenerate: re-simulate sessions")
    parser.add_argument("--check", action="store_true", help="compare with the golden outputs")
    parser.add_argument("--model", default=None, help="model file (default: the shipped one)")
    parser.add_argument("--root", type=Path, default=ROOT, help="folder of the sample sessions")
    args = parser.parse_args(argv)
    from realtime.transfer import DEFAULT_MODEL, EmotionTransfer

    model_path = Path(args.model) if args.model else DEFAULT_MODEL
    transfer = EmotionTransfer(model_path, threads=LIVE_MODEL_THREADS)
    model_sha = sha256(model_path)
    golden_dir = args.root / "golden"
    if args.regenerate:
        if args.recordings:
            for path in simulate_recordings(args.root):
                print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")
        for sample in SAMPLES:
            result = replay_sample(sample, transfer, args.root)
            transferred = transfer_sample(sample, transfer, args.root)
            summary, arrays = golden_of(sample, result, transferred, model_sha, args.root)
            write_golden(sample, summary, arrays, golden_dir)
            print(f"wrote {golden_dir / sample.name}.json/.npz: {len(result.gestures)} gestures -> "
                  f"{sample.target}")
    status = 0
    if args.check or not args.regenerate:
        for sample in SAMPLES:
            diffs = check_sample(sample, transfer, model_sha, args.root, golden_dir)
            print(f"{sample.name}: " + ("matches" if not diffs else f"{len(diffs)} differences"))
            for d in diffs:
                print(f"  {d}")
            status |= bool(diffs)
    return status


if __name__ == "__main__":
    sys.exit(main())
