"""The command line keeps its promises, run as a user runs it (``python -m emoglove ...`` in a
subprocess, real files in tmp_path): nothing overwritten, every bad input one line with exit status 2,
figures that are true. The option-by-option walk over edges is ``test_cli_edges.py``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from glove_io.recording import load_motion, save_motion
from glove_io.synth.stream import perform

ROOT = Path(__file__).resolve().parents[1]
TINY_TRAIN = ["--iterations", "2", "--performers", "1", "--seeds", "1", "--actions", "crawling,pointing",
              "--g-channels", "4", "--res-blocks", "1", "--batch-size", "4", "--threads", "1", "--quiet"]


def emoglove(*args, cwd: Path | None = None, timeout: float = 180, prelude: str | None = None,
             input_text: str | None = None) -> subprocess.CompletedProcess:
    """``python -m emoglove ARGS`` (``prelude``: Python run first in the same process)."""
    argv = [str(a) for a in args]
    if prelude is None:
        command = [sys.executable, "-m", "emoglove", *argv]
    else:
        command = [sys.executable, "-c",
                   f"import sys; {prelude}; from emoglove.cli import main; sys.exit(main({argv!r}))"]
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, cwd=cwd or ROOT,
                          env=env, input=input_text)


def one_line_error(done: subprocess.CompletedProcess, *needles: str) -> str:
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and " error: " in lines[0] and "Traceback" not in done.stderr, done.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def takes(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("takes")
    motion, _ = perform(6.0, "pointing", "neutral", 0, 0, 120.0)
    for ext in (".mcap", ".csv", ".bvh"):
        save_motion(root / f"take{ext}", motion)
    return root


# -- data loss ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("ext", [".mcap", ".csv"])
def test_transfer_onto_its_own_input_is_refused_and_the_take_is_kept(takes, tmp_path, ext):
    take = tmp_path / f"take{ext}"
    take.write_bytes((takes / f"take{ext}").read_bytes())
    before = digest(take)
    one_line_error(emoglove("transfer", take, "--to", "angry", "--out", take), "would overwrite the input")
    one_line_error(emoglove("transfer", take, "--to", "angry", "--out", f"{tmp_path}/"),
                   "would overwrite the input")
    assert digest(take) == before
    one_line_error(emoglove("transfer", tmp_path, "--to", "angry", "--out", tmp_path),
                   "is the input folder")
    assert digest(take) == before and sorted(p.name for p in tmp_path.iterdir()) == [take.name]


def test_transfer_replaces_an_existing_output_only_with_overwrite_and_out_dir_names_a_folder(takes, tmp_path):
    out = tmp_path / "out"
    done = emoglove("transfer", takes / "take.mcap", "--to", "sad", "--out", f"{out}/")
    assert done.returncode == 0, done.stderr
    written = out / "take.mcap"
    first = digest(written)
    written.write_bytes(b"the user's own edit\n")
    one_line_error(emoglove("transfer", takes / "take.mcap", "--to", "sad", "--out", written),
                   "already exists; give --overwrite")
    assert written.read_bytes() == b"the user's own edit\n"
    done = emoglove("transfer", takes / "take.mcap", "--to", "sad", "--out", written, "--overwrite")
    assert done.returncode == 0, done.stderr
    assert digest(written) == first  # the same transfer again, byte for byte


def test_folder_transfer_says_it_does_not_search_subfolders(takes, tmp_path):
    src = tmp_path / "in"
    (src / "day2").mkdir(parents=True)
    save_motion(src / "a.csv", load_motion(takes / "take.csv"))
    save_motion(src / "day2" / "b.csv", load_motion(takes / "take.csv"))
    done = emoglove("transfer", src, "--to", "happy", "--out", tmp_path / "out")
    assert done.returncode == 0, done.stderr
    assert "1 subfolder(s)" in done.stderr and "day2" in done.stderr and "not searched" in done.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["a.csv"]


def test_body_transfer_onto_its_own_input_is_refused(tmp_path):
    clip = tmp_path / "walk.bvh"
    clip.write_bytes((ROOT / "tests" / "fixtures" / "body").glob("*.bvh").__next__().read_bytes())
    before = digest(clip)
    one_line_error(emoglove("body", "transfer", clip, "--to", "angry", "--out", clip),
                   "would overwrite the input")
    assert digest(clip) == before


def test_corpus_build_keeps_a_labels_file_already_there(tmp_path):
    (tmp_path / "labels.csv").write_text("file,emotion\nmine.csv,angry\n")
    one_line_error(emoglove("corpus", "build", "--out", tmp_path, "--performers", "1", "--takes", "1"),
                   "labels.csv: already exists; give --overwrite")
    assert (tmp_path / "labels.csv").read_text() == "file,emotion\nmine.csv,angry\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["labels.csv"]
    done = emoglove("corpus", "build", "--out", tmp_path, "--performers", "1", "--takes", "1", "--overwrite")
    assert done.returncode == 0, done.stderr
    assert "mine.csv" not in (tmp_path / "labels.csv").read_text()
    # stderr is a pipe here: the progress bar writes whole lines, never a carriage return
    assert "\r" not in done.stderr and "corpus: 100%" in done.stderr


def test_corpus_build_performers_zero_is_refused_not_the_full_corpus(tmp_path):
    one_line_error(emoglove("corpus", "build", "--out", tmp_path / "c", "--performers", "0"),
                   "--performers: must be at least 1, got 0")
    assert not (tmp_path / "c").exists()


def test_record_does_not_replace_an_existing_take(takes, tmp_path):
    take = tmp_path / "take.mcap"
    take.write_bytes((takes / "take.mcap").read_bytes())
    before = digest(take)
    one_line_error(emoglove("record", "--device", "sim://?rate=120", "--out", take, "--duration", "0.5"),
                   "already exists; give --overwrite")
    one_line_error(emoglove("record", "--device", f"replay://{take}?speed=0", "--out", take, "--overwrite"),
                   "would overwrite the input")
    assert digest(take) == before
    done = emoglove("record", "--device", "sim://?rate=120", "--out", tmp_path / "new" / "t.mcap",
                    "--duration", "0.5")
    assert done.returncode == 0, done.stderr
    assert len(load_motion(tmp_path / "new" / "t.mcap")) > 0


@pytest.mark.parametrize("ext", [".csv", ".bvh", ".mcap"])
def test_simulate_and_transfer_write_into_a_missing_folder(takes, tmp_path, ext):
    done = emoglove("simulate", "--seconds", "2", "--out", tmp_path / "a" / "b" / f"sim{ext}")
    assert done.returncode == 0, done.stderr
    assert len(load_motion(tmp_path / "a" / "b" / f"sim{ext}")) == 240
    out = tmp_path / "c" / "d" / f"t{ext}"
    done = emoglove("transfer", takes / "take.mcap", "--to", "angry", "--out", out)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "c" / "d" / f"t{ext}").is_file()


def test_convert_onto_its_input_is_refused(takes, tmp_path):
    take = tmp_path / "take.csv"
    take.write_bytes((takes / "take.csv").read_bytes())
    one_line_error(emoglove("convert", take, take), "would overwrite the input")
    one_line_error(emoglove("convert", take, takes / "take.mcap"), "already exists")
    assert digest(take) == digest(takes / "take.csv")


# -- missing extras, fold cache ------------------------------------------------------------------------

NO_TORCH = "sys.modules['torch'] = None"  # what `import torch` meets after a plain `pip install .`


@pytest.mark.parametrize("argv", [
    ["train", "--out", "{tmp}/m.onnx", *TINY_TRAIN],
    ["evaluate", "--performers", "1", "--iterations", "1", "--cache", "{tmp}/cache", "--quiet"],
    ["body", "train", "--out", "{tmp}/b.onnx", "--dataset", str(ROOT / "tests" / "fixtures" / "body")],
    ["body", "evaluate", "--dataset", str(ROOT / "tests" / "fixtures" / "body")],
])
def test_training_without_torch_says_which_extra_to_install(argv, tmp_path):
    done = emoglove(*[a.replace("{tmp}", str(tmp_path)) for a in argv], prelude=NO_TORCH)
    one_line_error(done, "needs torch", "pip install 'emoglove[train]'")


def test_a_truncated_fold_cache_entry_is_a_miss_with_a_warning(tmp_path, caplog):
    torch = pytest.importorskip("torch")
    from training.evaluate import _load_cached, _save_cached
    from training.stargan import Generator, StarGANConfig

    cfg = StarGANConfig(image_shape=(3, 9, 54), n_labels=5, g_channels=4, g_res_blocks=1)
    gen = Generator(cfg)
    entry = tmp_path / "cache" / "fold.pt"
    _save_cached(entry, gen.state_dict(), [{"iteration": 0}])
    assert sorted(p.name for p in entry.parent.iterdir()) == ["fold.log.json", "fold.pt"]  # no temp left
    loaded = _load_cached(entry, cfg)
    assert loaded is not None
    for a, b in zip(gen.state_dict().values(), loaded.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    entry.write_bytes(entry.read_bytes()[:300])  # what a killed non-atomic writer left behind
    with caplog.at_level("WARNING"):
        assert _load_cached(entry, cfg) is None
    assert "unreadable fold cache entry" in caplog.text and str(entry) in caplog.text


@pytest.mark.slow
def test_evaluate_recovers_from_a_truncated_cache_entry(tmp_path):
    """The same as a user sees it (minutes on two cores, so not in CI)."""
    args = ["evaluate", "--performers", "1", "--iterations", "1", "--threads", "1", "--quiet", "--json",
            "--cache", tmp_path / "cache"]
    first = emoglove(*args, timeout=1200)
    assert first.returncode == 0, first.stderr
    entry = sorted((tmp_path / "cache").glob("*.pt"))[0]
    entry.write_bytes(entry.read_bytes()[:1000])
    second = emoglove(*args, timeout=1200)
    assert second.returncode == 0, second.stderr
    assert "unreadable fold cache entry" in second.stderr and second.stdout == first.stdout


def test_evaluate_help_shows_the_cache_folder():
    done = emoglove("evaluate", "--help")
    assert done.returncode == 0
    assert str(Path.home() / ".cache" / "emoglove" / "eval") in " ".join(done.stdout.split())


# -- training: reproducible bytes, summaries, label files ----------------------------------------------

def test_two_identical_trainings_write_identical_model_files(tmp_path):
    pytest.importorskip("torch")
    for name in ("a", "b"):
        done = emoglove("train", "--out", tmp_path / f"{name}.onnx", "--seed", "1", *TINY_TRAIN)
        assert done.returncode == 0, done.stderr
    assert (tmp_path / "a.onnx").read_bytes() == (tmp_path / "b.onnx").read_bytes()
    from training.export import read_metadata

    assert "seconds" not in read_metadata(tmp_path / "a.onnx")["training"]
    assert "seconds" in json.loads((tmp_path / "a.train.json").read_text())
    first = digest(tmp_path / "a.onnx")
    one_line_error(emoglove("train", "--out", tmp_path / "a.onnx", *TINY_TRAIN), "a.log.csv: already exists")
    assert digest(tmp_path / "a.onnx") == first


def _labels(tmp_path: Path, takes: Path, text: str, bom: bool = False) -> Path:
    for emotion in ("neutral", "angry"):
        motion, _ = perform(3.0, "pointing", emotion, 0, 0, 120.0)
        save_motion(tmp_path / f"{emotion}.csv", motion)
    path = tmp_path / "labels.csv"
    path.write_bytes(("\ufeff" if bom else "").encode() + text.encode())
    return path


def test_no_synthetic_training_from_a_bom_labels_file_warns_and_lists_no_synthetic_settings(tmp_path, takes):
    pytest.importorskip("torch")
    labels = _labels(tmp_path, takes, "file,emotion\nneutral.csv,neutral\nangry.csv,angry\n", bom=True)
    done = emoglove("train", "--out", tmp_path / "m.onnx", "--no-synthetic", "--labels", labels, *TINY_TRAIN)
    assert done.returncode == 0, done.stderr
    assert "2 row(s) without start_s/end_s" in done.stderr and "one gesture" in done.stderr
    summary = json.loads((tmp_path / "m.train.json").read_text())
    assert summary["synthetic"] is False
    assert not {"performers", "seeds", "actions"} & set(summary)


@pytest.mark.parametrize("text, needles", [
    ("file,emotion\n", ["a header but no rows"]),
    ("", ["empty file"]),
    ("path;emotion\nangry.csv;angry\n", ["header lacks file,emotion", "path;emotion"]),
    ("file,emotion\nneutral.csv,neutral\n", ["one emotion only (neutral)"]),
])
def test_bad_label_files_are_named_exactly(tmp_path, takes, text, needles):
    labels = _labels(tmp_path, takes, text, bom=True)
    done = emoglove("train", "--out", tmp_path / "m.onnx", "--no-synthetic", "--labels", labels, *TINY_TRAIN)
    one_line_error(done, *needles)
    assert not (tmp_path / "m.onnx").exists()


def test_one_emotion_labels_with_the_synthetic_corpus_warn(tmp_path, takes):
    pytest.importorskip("torch")
    labels = _labels(tmp_path, takes, "file,emotion,start_s,end_s\nneutral.csv,neutral,0,2\n")
    done = emoglove("train", "--out", tmp_path / "m.onnx", "--labels", labels, *TINY_TRAIN)
    assert done.returncode == 0, done.stderr
    assert "every row is labelled neutral" in done.stderr


def test_no_training_data_names_the_option_given(tmp_path):
    one_line_error(emoglove("train", "--out", tmp_path / "m.onnx", "--no-synthetic", *TINY_TRAIN),
                   "--no-synthetic was given")
    one_line_error(emoglove("train", "--out", tmp_path / "m.onnx", "--performers", "0"),
                   "--performers: must be at least 1")


# -- CSV: the side, other tools' files ------------------------------------------------------------------

def test_a_left_hand_stays_left_through_csv(tmp_path):
    motion, _ = perform(2.0, "gripping", "neutral", 0, 0, 120.0)
    motion.left_hand = True
    save_motion(tmp_path / "left.mcap", motion)
    for src, dst in (("left.mcap", "left.csv"), ("left.csv", "back.mcap")):
        done = emoglove("convert", tmp_path / src, tmp_path / dst)
        assert done.returncode == 0, done.stderr
    assert (tmp_path / "left.csv").read_text().startswith("# hand: left\n")
    assert load_motion(tmp_path / "back.mcap").left_hand is True
    right, _ = perform(2.0, "gripping", "neutral", 0, 0, 120.0)
    save_motion(tmp_path / "right.csv", right)
    assert (tmp_path / "right.csv").read_text().startswith("time_s,")  # plain CSV for other tools
    assert load_motion(tmp_path / "right.csv").left_hand is False


def _foreign_csv(tmp_path: Path, takes: Path, transform) -> Path:
    lines = (takes / "take.csv").read_text().splitlines()[:6]
    path = tmp_path / "foreign.csv"
    path.write_text("\n".join(transform(lines)) + "\n")
    return path


def test_quoted_numbers_are_read(tmp_path, takes):
    path = _foreign_csv(tmp_path, takes, lambda ls: [ls[0]] + [",".join(f'"{v}"' for v in ln.split(","))
                                                               for ln in ls[1:]])
    done = emoglove("convert", path, tmp_path / "out.mcap")
    assert done.returncode == 0, done.stderr
    np.testing.assert_allclose(load_motion(tmp_path / "out.mcap").angles,
                               load_motion(takes / "take.csv").angles[:5], atol=1e-4)


@pytest.mark.parametrize("transform, needles", [
    (lambda ls: [ln.replace(",", ";") for ln in ls], ["separated by ';'", "line 1"]),
    (lambda ls: [ls[0], ls[1], ls[2] + ",7.5", *ls[3:]], ["row 2 (line 3) has 83 fields; the header has 82"]),
    (lambda ls: [ls[0], ls[1], re.sub(r"^([^,]*),([^,]*),", r"\1,1e6,", ls[2]), *ls[3:]],
     ["row 2 (line 3), column elbow_x", "1e+06 is outside +-720"]),
])
def test_foreign_csv_faults_are_one_line_naming_row_and_column(tmp_path, takes, transform, needles):
    path = _foreign_csv(tmp_path, takes, transform)
    one_line_error(emoglove("convert", path, tmp_path / "out.mcap"), str(path), *needles)
    assert not (tmp_path / "out.mcap").exists()


# -- keyframes, devices, serve -------------------------------------------------------------------------

def test_keyframes_error_never_rises_with_k_and_the_summary_keeps_the_star():
    done = emoglove("keyframes", "--kmin", "3", "--kmax", "6", "--performers", "1")
    assert done.returncode == 0, done.stderr
    rows = [ln for ln in done.stdout.splitlines() if re.match(r"\| \d+ \|", ln)]
    errors = np.array([[float(v) for v in ln.strip("|").split("|")[1:]] for ln in rows])
    assert errors.shape[0] == 4 and (np.diff(errors, axis=0) <= 1e-9).all(), done.stdout
    last = done.stdout.strip().splitlines()[-1]
    assert re.search(r"k chosen for the hand \(all actions\): 6\* \(\* no k up to 6 reaches 1 deg\)", last)


def test_keyframes_kmax_is_capped_at_the_shortest_gesture():
    from glove_io.labels import ACTIONS, EMOTIONS
    from glove_io.synth import generate_gesture

    shortest = min(len(generate_gesture(a, e, performer=0, seed=0)) for a in ACTIONS for e in EMOTIONS)
    done = emoglove("keyframes", "--kmin", shortest, "--kmax", "500", "--performers", "1", timeout=600)
    assert done.returncode == 0, done.stderr
    assert f"--kmax 500 capped at {shortest}" in done.stderr
    assert [ln.split("|")[1].strip() for ln in done.stdout.splitlines() if re.match(r"\| \d+ \|", ln)] == [
        str(shortest)]


def test_replay_url_refuses_a_misspelt_option(takes, tmp_path):
    one_line_error(emoglove("record", "--device", f"replay://{takes / 'take.mcap'}?sped=0",
                            "--out", tmp_path / "x.mcap"), "unknown option 'sped'", "speed, batch")
    assert not (tmp_path / "x.mcap").exists()


def test_serve_noise_on_the_pty_shows_up_as_errors_in_the_reader(tmp_path):
    import time

    server = subprocess.Popen([sys.executable, "-m", "emoglove", "serve", "--device",
                               "sim://?action=gripping&rate=120", "--pty", "--noise", "--duration", "30"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                              env=dict(os.environ, PYTHONPATH=str(ROOT)))
    try:
        line = server.stdout.readline()
        assert line.startswith("pty: "), line + server.stderr.read()
        pty = line.split()[1]
        time.sleep(0.2)
        done = emoglove("record", "--device", f"serial://{pty}?protocol=binary", "--out", tmp_path / "n.mcap",
                        "--duration", "3")
        assert done.returncode == 0, done.stderr
        errors = int(re.search(r"errors (\d+)", done.stdout.splitlines()[-1]).group(1))
        assert errors > 0, done.stdout
    finally:
        server.terminate()
        server.wait(10)
