"""The corpus on disk: deterministic (same seed, identical manifest hash), loadable with labels and
ground-truth pairs, checked on load; and the ``emoglove corpus`` / ``emoglove simulate`` commands
on real files (MCAP through glove_io.recording, CSV)."""

import json

import numpy as np
import pytest

from emoglove.cli import main
from glove_io.errors import BadInput
from glove_io.labels import ACTIONS, EMOTIONS
from glove_io.synth import GENERATOR_VERSION, generate_gesture
from glove_io.synth.corpus import build_corpus, load_corpus, manifest_hash


@pytest.fixture(scope="module")
def corpus_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("corpus") / "a"
    build_corpus(out, seed=7, performers=3, takes=2)
    return out


def test_same_seed_gives_an_identical_manifest_and_files(corpus_dir, tmp_path):
    again = build_corpus(tmp_path / "b", seed=7, performers=3, takes=2)
    assert manifest_hash(again) == manifest_hash(corpus_dir / "manifest.json")
    for name in ("clips.npz", "labels.csv", "manifest.json"):
        assert (tmp_path / "b" / name).read_bytes() == (corpus_dir / name).read_bytes(), name


def test_a_different_seed_gives_a_different_hash(corpus_dir, tmp_path):
    other = build_corpus(tmp_path / "c", seed=8, performers=3, takes=2)
    first = json.loads((corpus_dir / "manifest.json").read_text())
    second = json.loads(other.read_text())
    assert first["content_hash"] != second["content_hash"]
    assert manifest_hash(other) != manifest_hash(corpus_dir / "manifest.json")


def test_manifest_describes_the_data_set(corpus_dir):
    m = json.loads((corpus_dir / "manifest.json").read_text())
    assert m["format"] == "emoglove-synth-corpus" and m["format_version"] == 1
    assert m["generator_version"] == GENERATOR_VERSION
    assert m["seed"] == 7 and m["performers"] == [0, 1, 2] and m["takes"] == 2
    assert m["clips"] == 3 * 7 * 2 * 5 and m["pairs"] == 3 * 7 * 2
    assert set(m["files"]) == {"clips.npz", "labels.csv"}


def test_load_gives_labelled_clips_and_ground_truth_pairs(corpus_dir):
    c = load_corpus(corpus_dir)
    assert len(c) == 210
    assert set(c.action) == set(ACTIONS) and set(c.emotion) == set(EMOTIONS)
    pairs = c.pairs()
    assert len(pairs) == 42
    for members in pairs.values():
        assert set(members) == set(EMOTIONS)
        idx = list(members.values())
        for labels in (c.action, c.performer, c.take, c.seed):
            assert len({labels[i] for i in idx}) == 1
    clip = c.clip(int(c.select(action="pushing", emotion="sad", performer=2)[0]))
    fresh = generate_gesture("pushing", "sad", 2, clip.meta["seed"])
    assert np.allclose(clip.angles, fresh.angles, atol=0.006)  # stored as centidegrees
    assert clip.meta["action"] == "pushing" and clip.meta["emotion"] == "sad"
    labels = (corpus_dir / "labels.csv").read_text().splitlines()
    assert labels[0].startswith("clip,action,emotion,performer,take,seed,pair") and len(labels) == 211


def test_a_modified_corpus_is_refused(corpus_dir, tmp_path):
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "manifest.json").write_bytes((corpus_dir / "manifest.json").read_bytes())
    data = bytearray((corpus_dir / "clips.npz").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (bad / "clips.npz").write_bytes(bytes(data))
    with pytest.raises(BadInput, match="clips.npz.*SHA-256"):
        load_corpus(bad)
    with pytest.raises(BadInput, match="no corpus manifest"):
        load_corpus(tmp_path / "nowhere")
    (bad / "manifest.json").write_text('{"format": "something else"}')
    with pytest.raises(BadInput, match="not an emoglove corpus"):
        load_corpus(bad)


def test_corpus_commands(tmp_path, capsys):
    assert main(["corpus", "build", "--out", str(tmp_path / "c"), "--seed", "3", "--performers", "2",
                 "--takes", "1"]) == 0
    assert "manifest hash" in capsys.readouterr().out
    assert len(load_corpus(tmp_path / "c")) == 2 * 7 * 5
    assert main(["corpus", "plot", "--out", str(tmp_path / "fig"), "--action", "patting"]) == 0
    pngs = sorted(p.name for p in (tmp_path / "fig").glob("*.png"))
    assert pngs == sorted([f"patting_{e}.png" for e in EMOTIONS] + ["patting_emotions.png"])
    assert all((tmp_path / "fig" / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    assert main(["corpus", "plot", "--out", str(tmp_path / "fig"), "--action", "waving"]) == 2
    assert "unknown action 'waving'" in capsys.readouterr().err
    assert main(["corpus", "build", "--out", str(tmp_path / "d"), "--seed", "-4"]) == 2


def test_simulate_writes_mcap_and_csv(tmp_path, capsys):
    from glove_io.recording import load_motion

    out = tmp_path / "sad.mcap"
    assert main(["simulate", "--action", "all", "--emotion", "sad", "--seconds", "12", "--out", str(out),
                 "--seed", "2", "--performer", "4"]) == 0
    motion = load_motion(out)
    assert len(motion) == 12 * 120
    assert motion.meta["emotion"] == "sad" and motion.meta["performer"] == 4
    assert [g["action"] for g in motion.meta["gestures"]] == list(ACTIONS[: len(motion.meta["gestures"])])
    csv = tmp_path / "clip.csv"
    assert main(["simulate", "--action", "gripping", "--emotion", "angry", "--clip", "--out", str(csv)]) == 0
    clip = load_motion(csv)
    assert np.allclose(clip.angles, generate_gesture("gripping", "angry").angles, atol=1e-6)
    assert main(["simulate", "--emotion", "glum", "--seconds", "2", "--out", str(csv)]) == 2
    assert "unknown emotion 'glum'" in capsys.readouterr().err
