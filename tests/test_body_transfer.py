"""realtime.body.transfer and `emoglove body transfer`: whole clips through a generator to BVH/positions.

Generators here are plain functions on the image (identity; one that doubles every velocity column),
so the pipeline's own behaviour (windows, Eq. 6 timing, chaining of the root's travel, IK, writing) is
checked apart from any trained model; the shipped ONNX model is tested at the end. bvhio is the
independent BVH reader.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import bvhio
import numpy as np
import pytest

from glove_io.bvh import forward_kinematics, read_bvh
from glove_io.errors import BadInput
from realtime.body.metrics import mean_joint_speed
from realtime.body.output import write_result
from realtime.body.representation import BodyCodec, body_joints
from realtime.body.transfer import DEFAULT_BODY_MODEL, BodyTransfer, split_windows
from tests.body_fixtures import fitted_codec
from tests.bvh_helpers import bvhio_positions
from tests.cli_helpers import emoglove

FIXTURES = Path(__file__).parent / "fixtures" / "body"
BANDAI = FIXTURES / "bandai"
WALK = BANDAI / "data" / "dataset-1_walk_normal_001.bvh"


@pytest.fixture(scope="module")
def codec() -> BodyCodec:
    return fitted_codec()


def _velocity_scaler(codec: BodyCodec, factor: float):
    """A stand-in generator that makes every joint `factor` times faster (velocity columns scaled)."""
    def generate(images: np.ndarray, conditions: np.ndarray) -> np.ndarray:
        out = images.copy()
        for i, img in enumerate(images):
            pos, vel = codec.decode_keys(img)
            lo, hi = codec.norm.p_min[:, codec.n_joints:], codec.norm.p_max[:, codec.n_joints:]
            v = (vel * factor).transpose(2, 0, 1)  # (3, k, J)
            out[i, :, :, codec.n_joints:] = (v - lo[:, None]) / (hi - lo)[:, None]
        return out
    return generate


def test_split_windows_share_boundaries() -> None:
    assert split_windows(40, 30) == [(0, 40)]
    w = split_windows(100, 30)
    assert w[0][0] == 0 and w[-1][1] == 100
    assert all(a[1] - 1 == b[0] for a, b in zip(w[:-1], w[1:], strict=True))
    assert all(15 <= b - a <= 45 for a, b in w)


def test_identity_generator_gives_the_input_back(codec: BodyCodec) -> None:
    m = read_bvh(WALK)
    pos, _ = forward_kinematics(m)
    r = BodyTransfer(codec, lambda im, c: im).transfer(m, "angry", window_frames=15)
    assert abs(len(r.positions) - m.n_frames) <= 1
    n = min(len(r.positions), m.n_frames)
    j = body_joints(m)
    assert np.linalg.norm(r.positions[:n, j] - pos[:n, j], axis=-1).mean() < 1.0
    np.testing.assert_allclose(r.positions[n - 1, 1], pos[n - 1, 1], atol=2.0)  # travel restored
    assert r.motion.names == m.names


def test_faster_velocities_make_a_shorter_faster_clip_that_travels_as_far(codec: BodyCodec) -> None:
    m = read_bvh(WALK)
    pos, _ = forward_kinematics(m)
    r = BodyTransfer(codec, _velocity_scaler(codec, 2.0), mode="raw").transfer(m, "angry", window_frames=15)
    assert len(r.positions) == pytest.approx(m.n_frames / 2, abs=3)  # Eq. 6: twice the speed, half the time
    j = body_joints(m)
    ratio = mean_joint_speed(r.positions[:, j], m.frame_time) / mean_joint_speed(pos[:, j], m.frame_time)
    assert 1.7 < ratio < 2.3
    travel_in = np.linalg.norm(pos[-1, 1, [0, 2]] - pos[0, 1, [0, 2]])
    travel_out = np.linalg.norm(r.positions[-1, 1, [0, 2]] - r.positions[0, 1, [0, 2]])
    assert travel_out == pytest.approx(travel_in, rel=0.05)


def test_outputs_load_in_bvhio_with_input_names_and_fk_within_1cm(codec: BodyCodec, tmp_path: Path) -> None:
    m = read_bvh(WALK)
    r = BodyTransfer(codec, _velocity_scaler(codec, 0.6), mode="raw").transfer(m, "sad", window_frames=15)
    bvh = write_result(tmp_path / "out.bvh", r)
    root = bvhio.readAsHierarchy(str(bvh))
    assert [j.Name for j, _, _ in root.layout()] == m.names
    frames = [0, len(r.positions) // 2, len(r.positions) - 1]
    got = bvhio_positions(bvh, frames)
    assert np.abs(got - r.positions[frames]).max() < 1.0
    npz = np.load(write_result(tmp_path / "out.npz", r, attribution="the data set, CC BY-NC"))
    np.testing.assert_allclose(npz["positions"], r.positions)
    assert list(npz["joint_names"]) == m.names and str(npz["attribution"]) == "the data set, CC BY-NC"
    csv = write_result(tmp_path / "out.csv", r)
    header = csv.read_text().splitlines()[0].split(",")
    assert header[:4] == ["time_s", "joint_Root_x", "joint_Root_y", "joint_Root_z"]
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert table.shape == (len(r.positions), 1 + 3 * m.n_joints)
    with pytest.raises(BadInput, match="unknown output type"):
        write_result(tmp_path / "out.txt", r)


def test_delta_mode_keeps_only_what_the_label_changes(codec: BodyCodec) -> None:
    """x + G(x, target) - G(x, neutral): a label-blind change (here: doubled speed) cancels out."""
    m = read_bvh(WALK)
    images = BodyTransfer(codec, lambda im, c: im).encode_clip(m, window_frames=15)[0]
    blind = BodyTransfer(codec, _velocity_scaler(codec, 2.0), mode="delta")
    np.testing.assert_allclose(blind.generate(images, blind.condition("angry")), images, atol=1e-6)

    def angry_is_faster(ims: np.ndarray, conds: np.ndarray) -> np.ndarray:
        fast = _velocity_scaler(codec, 1.5)(ims, conds)
        return np.where(conds[:, :1, None, None] > 0.5, fast, ims)  # column 0 of the condition is angry

    bt = BodyTransfer(codec, angry_is_faster, mode="delta")
    expected = _velocity_scaler(codec, 1.5)(images, None)
    np.testing.assert_allclose(bt.generate(images, bt.condition("angry")), expected, atol=1e-6)
    np.testing.assert_allclose(bt.generate(images, bt.condition("angry", strength=0.0)), images, atol=1e-6)

    def angry_is_noisy(ims: np.ndarray, conds: np.ndarray) -> np.ndarray:
        noise = np.random.default_rng(0).normal(0, 0.05, ims.shape).astype(np.float32)
        return ims + noise * (conds[:, :1, None, None] > 0.5)

    posture = BodyTransfer(codec, angry_is_noisy, mode="posture")
    out = posture.generate(images, posture.condition("angry"))
    shift = (out - images)[:, :, :, :codec.n_joints]  # positions: one shift per window, joint and plane
    np.testing.assert_allclose(shift, np.broadcast_to(shift[:, :, :1], shift.shape), atol=1e-6)
    assert np.abs((out - images)[:, :, :, codec.n_joints:]).max() > 0.01  # velocities change key by key


def test_bad_inputs(codec: BodyCodec) -> None:
    bt = BodyTransfer(codec, lambda im, c: im)
    with pytest.raises(BadInput, match="unknown emotion"):
        bt.transfer(read_bvh(WALK), "fearful")
    with pytest.raises(BadInput, match="cannot map the skeleton"):
        bt.transfer(read_bvh(FIXTURES / "xyz_arm.bvh"), "angry", where="xyz_arm.bvh")


# --- the shipped model and the CLI ------------------------------------------------------------------
def _cli(*args: str) -> subprocess.CompletedProcess:
    return emoglove("body", *args, timeout=120)


def test_shipped_model_is_there_with_its_attribution() -> None:
    assert DEFAULT_BODY_MODEL.is_file()
    note = DEFAULT_BODY_MODEL.with_name("body_stargan_ATTRIBUTION.md").read_text()
    assert "CC BY-NC 4.0" in note and "Bandai Namco" in note
    bt = BodyTransfer.from_onnx()
    assert bt.emotions == ("angry", "happy", "neutral", "sad")
    assert "CC BY-NC 4.0" in bt.attribution and "Bandai Namco" in bt.attribution  # from the ONNX metadata
    assert bt.codec.joint_names[0] == "Hips" and bt.codec.n_joints == 21
    # Delta mode: the neutral target changes nothing but the keyframing (x + G(x, n) - G(x, n) = x).
    m = read_bvh(WALK)
    pos, _ = forward_kinematics(m)
    r = bt.transfer(m, "neutral")
    n = min(len(r.positions), m.n_frames)
    j = body_joints(m)
    assert np.linalg.norm(r.positions[:n, j] - pos[:n, j], axis=-1).mean() < 1.0
    angry = bt.transfer(m, "angry")
    assert np.isfinite(angry.positions).all() and angry.motion.names == m.names


def test_cli_transfer_writes_a_bvh_that_bvhio_loads(tmp_path: Path) -> None:
    out = tmp_path / "angry.bvh"
    res = _cli("transfer", str(WALK), "--to", "angry", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "mean joint speed" in res.stdout
    root = bvhio.readAsHierarchy(str(out))
    assert [j.Name for j, _, _ in root.layout()] == read_bvh(WALK).names
    res = _cli("transfer", str(WALK), "--to", "sad", "--out", str(tmp_path / "sad.npz"), "--strength", "0.5",
               "--mode", "relative")
    assert res.returncode == 0, res.stderr
    assert np.load(tmp_path / "sad.npz")["positions"].shape[1:] == (22, 3)


def test_cli_bad_input_exits_2_with_one_line(tmp_path: Path) -> None:
    res = _cli("transfer", str(WALK), "--to", "fearful", "--out", str(tmp_path / "x.bvh"))
    assert res.returncode == 2 and "unknown emotion" in res.stderr and len(res.stderr.splitlines()) == 1
    broken = tmp_path / "broken.bvh"
    broken.write_text(WALK.read_text()[:5000])
    res = _cli("transfer", str(broken), "--to", "angry", "--out", str(tmp_path / "x.bvh"))
    assert res.returncode == 2 and "broken.bvh" in res.stderr and len(res.stderr.splitlines()) == 1
    res = _cli("transfer", str(WALK), "--to", "angry", "--out", str(tmp_path / "x.txt"))
    assert res.returncode == 2 and "unknown file type" in res.stderr


def _long_take(path: Path, repeats: int) -> Path:
    """The fixture walk repeated end to end (the hips' travel continued): a long take, written quickly."""
    m = read_bvh(WALK)
    pos_cols = m.position_columns(0) + m.position_columns(1)
    step = m.data[-1] - m.data[0]
    blocks = []
    for k in range(repeats):
        block = m.data.copy()
        block[:, pos_cols] += k * step[pos_cols]
        blocks.append(block)
    from glove_io.bvh import write_bvh

    return write_bvh(path, m.with_data(np.concatenate(blocks)))


def test_long_takes_report_progress_to_the_end(codec: BodyCodec, tmp_path: Path) -> None:
    long = read_bvh(_long_take(tmp_path / "long.bvh", 20))  # 800 frames: 27 windows
    seen: list[tuple[int, int]] = []
    BodyTransfer(codec, lambda im, c: im).transfer(long, "sad", progress=lambda d, t: seen.append((d, t)))
    done = [d for d, _ in seen]
    assert done == sorted(done) and seen[-1][0] == seen[-1][1] == 3 * len(split_windows(long.n_frames))
    res = _cli("transfer", str(tmp_path / "long.bvh"), "--to", "sad", "--out", str(tmp_path / "out.bvh"))
    assert res.returncode == 0, res.stderr
    assert "long.bvh to sad" in res.stderr and "window" in res.stderr  # the bar (cleared when done)


def test_cli_folder_to_folder_skips_a_bad_file_and_says_so(tmp_path: Path) -> None:
    src = tmp_path / "in"
    src.mkdir()
    (src / "walk.bvh").write_text(WALK.read_text())
    (src / "broken.bvh").write_text(WALK.read_text()[:3000])
    (src / "notes.txt").write_text("not motion")
    res = _cli("transfer", str(src), "--to", "happy", "--out", str(tmp_path / "out"))
    assert res.returncode == 2
    assert "broken.bvh" in res.stderr and "1 of 2 files" in res.stderr
    assert read_bvh(tmp_path / "out" / "walk.bvh").names == read_bvh(WALK).names
    assert not (tmp_path / "out" / "broken.bvh").exists()
    res = _cli("transfer", str(src), "--to", "happy", "--out", str(tmp_path / "out" / "walk.bvh"))
    assert res.returncode == 2 and "must be a folder" in res.stderr


def test_relative_mode_scales_the_clips_own_motion_and_timing(codec: BodyCodec) -> None:
    """"relative": pose = own mean + shift + gain x own deviation; timing = own durations / one factor."""
    m = read_bvh(WALK)
    pos, _ = forward_kinematics(m)
    j = body_joints(m)
    same = BodyTransfer(codec, lambda im, c: im, mode="relative").transfer(m, "angry", window_frames=15)
    assert same.motion.n_frames == m.n_frames
    np.testing.assert_allclose(same.positions, pos, atol=1e-3)
    def angry_is_faster(ims: np.ndarray, conds: np.ndarray) -> np.ndarray:
        return np.where(conds[:, :1, None, None] > 0.5, _velocity_scaler(codec, 2.0)(ims, conds), ims)

    r = BodyTransfer(codec, angry_is_faster, mode="relative").transfer(m, "angry", window_frames=15)
    assert len(r.positions) == pytest.approx(m.n_frames / 2, abs=3)
    ratio = mean_joint_speed(r.positions[:, j], m.frame_time) / mean_joint_speed(pos[:, j], m.frame_time)
    assert 1.7 < ratio < 2.3
    # A nearly still take: generator noise cannot make it move (delta mode turns the noise into motion).
    still = m.with_data(np.repeat(m.data[:1], m.n_frames, axis=0) + np.random.default_rng(1).normal(
        0, 0.01, m.data.shape))

    def noisy(ims: np.ndarray, conds: np.ndarray) -> np.ndarray:
        noise = np.random.default_rng(0).normal(0, 0.02, ims.shape).astype(np.float32)
        return ims + noise * (conds[:, :1, None, None] > 0.5)

    v_in = mean_joint_speed(forward_kinematics(still)[0][:, j], m.frame_time)
    speeds = {mode: mean_joint_speed(BodyTransfer(codec, noisy, mode=mode).transfer(
        still, "angry", window_frames=15).positions[:, j], m.frame_time) for mode in ("delta", "relative")}
    assert speeds["relative"] < 5 * v_in < speeds["delta"]
