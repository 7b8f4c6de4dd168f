"""Conversions between MCAP, CSV and BVH keep the motion; our BVH loads in bvhio (a reader nobody here
wrote); hand BVH from other tools (other names, channel orders, axes, a left hand) reads as the same
pose."""

import subprocess
import sys

import bvhio
import numpy as np
import pytest

from glove_io import bvh
from glove_io.frame import Frame
from glove_io.motion import HandMotion
from glove_io.recording import RecordingWriter, load_motion, read_csv, read_recording, save_motion
from glove_io.recording.csv_io import HEADER
from glove_io.recording.hand_bvh import canonical_joint, hand_bvh_motion
from glove_io.skeleton import JOINT_LIMITS_DEG, JOINT_NAMES, euler_to_matrix, forward_kinematics
from glove_io.synth import generate_gesture


def _live_like_recording(path, n=360, rate=120.0):
    """A recording as `emoglove record` writes one: device clock in whole microseconds, jittery host clock."""
    motion = generate_gesture("gripping", "angry", performer=1, seed=2, rate=rate)
    angles = np.resize(motion.angles, (n, 27, 3))
    jitter = np.random.default_rng(0).uniform(0, 2e-3, n)
    with RecordingWriter(path, "sim://") as writer:
        for i in range(n):
            writer.write_frame(Frame(angles[i], i, round(i * 1e6 / rate), 100 + i / rate + jitter[i]))
    return read_recording(path).motion


def _convert(src, dst):
    done = subprocess.run([sys.executable, "-m", "emoglove", "convert", str(src), str(dst)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done


def test_mcap_to_csv_to_mcap_keeps_angles_and_microsecond_times(tmp_path):
    original = _live_like_recording(tmp_path / "a.mcap")
    _convert(tmp_path / "a.mcap", tmp_path / "a.csv")
    _convert(tmp_path / "a.csv", tmp_path / "b.mcap")
    back = read_recording(tmp_path / "b.mcap").motion
    assert len(back) == len(original)
    assert np.max(np.abs(back.times - original.times)) <= 1e-6
    assert np.max(np.abs(back.angles - original.angles)) <= 0.01
    header = (tmp_path / "a.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == HEADER and header[:4] == ["time_s", "elbow_x", "elbow_y", "elbow_z"]


def test_mcap_to_bvh_to_csv_keeps_angles_and_times_to_a_frame(tmp_path):
    original = _live_like_recording(tmp_path / "a.mcap")
    _convert(tmp_path / "a.mcap", tmp_path / "a.bvh")
    _convert(tmp_path / "a.bvh", tmp_path / "a.csv")
    back = read_csv(tmp_path / "a.csv")
    assert len(back) == len(original)
    assert np.max(np.abs(back.times - original.times)) <= 1 / 120
    assert np.max(np.abs(back.angles - original.angles)) <= 0.01


def test_our_bvh_loads_in_bvhio_with_our_joints_and_frame_count(tmp_path):
    original = _live_like_recording(tmp_path / "a.mcap", n=200)
    path = tmp_path / "a.bvh"
    save_motion(path, original)
    root = bvhio.readAsHierarchy(str(path))
    assert [joint.Name for joint, _, _ in root.layout()] == list(JOINT_NAMES)
    container = bvhio.readAsBvh(str(path))
    assert container.FrameCount == 200
    assert abs(container.FrameTime - 1 / 120) < 1e-6
    assert container.Root.Name == "elbow"
    assert container.Root.Channels == ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
                                       "Yrotation"]


def test_bvh_fk_in_bvhio_matches_our_fk(tmp_path):
    """The offsets and channel order we write mean the same pose to an independent reader."""
    motion = HandMotion(np.arange(3) / 60, _valid_angles(3))
    path = tmp_path / "pose.bvh"
    save_motion(path, motion)
    root = bvhio.readAsHierarchy(str(path))
    ours = forward_kinematics(motion.angles)
    for frame in range(3):
        root.loadPose(frame)
        theirs = np.array([list(joint.PositionWorld) for joint, _, _ in root.layout()])
        np.testing.assert_allclose(theirs, ours[frame], atol=1e-2)  # angles written to 1e-4 degree


def _valid_angles(n, seed=0):
    rng = np.random.default_rng(seed)
    lo, hi = JOINT_LIMITS_DEG[..., 0], JOINT_LIMITS_DEG[..., 1]
    return lo + (hi - lo) * rng.uniform(0, 1, (n, 27, 3))


@pytest.mark.parametrize("left", [False, True])
def test_a_left_or_right_hand_survives_bvh(tmp_path, left):
    motion = HandMotion(np.arange(50) / 100, _valid_angles(50), left)
    save_motion(tmp_path / "h.bvh", motion)
    back = load_motion(tmp_path / "h.bvh")
    assert back.left_hand == left
    np.testing.assert_allclose(back.angles, motion.angles, atol=1e-4)
    if left:  # other tools see a mirrored hierarchy: the thumb on the -x side
        root = bvhio.readAsHierarchy(str(tmp_path / "h.bvh"))
        thumb = next(j for j, _, _ in root.layout() if j.Name == "thumb_tip")
        assert thumb.PositionWorld.x < 0


def _foreign_bvh(motion, path, left=False):
    """The same performance as another tool would write it: Mixamo-like names, Y-up axes,
    Xrotation Yrotation Zrotation channels."""
    ours = hand_bvh_motion(motion)
    axes = euler_to_matrix(np.array([-90.0, 0.0, 0.0]))  # our +Z (along the forearm) becomes +Y
    _, glob = bvh.forward_kinematics(ours)
    side = "Left" if left else "Right"
    names = {"elbow": f"mixamorig:{side}ForeArm", "wrist": f"mixamorig:{side}Hand", "palm": f"{side}Palm"}
    for finger in ("thumb", "index", "middle", "ring", "little"):
        word = "Pinky" if finger == "little" else finger.capitalize()
        parts = (["metacarpal", "proximal", "distal", "tip"] if finger == "thumb" else
                 ["metacarpal", "proximal", "intermediate", "distal", "tip"])
        for i, part in enumerate(parts):
            names[f"{finger}_{part}"] = f"mixamorig:{side}Hand{word}{i + 1 if finger == 'thumb' else i}"
    local = np.empty_like(glob)
    joints = []
    for j, joint in enumerate(ours.joints):
        g = axes @ glob[:, j] @ axes.T
        parent = np.eye(3) if joint.parent < 0 else axes @ glob[:, joint.parent] @ axes.T
        local[:, j] = np.swapaxes(parent, -1, -2) @ g
        channels = ("Xrotation", "Yrotation", "Zrotation")
        if j == 0:
            channels = ("Xposition", "Yposition", "Zposition", *channels)
        joints.append(bvh.BvhJoint(names[joint.name], joint.parent, axes @ joint.offset, channels,
                                   None if joint.end_site is None else axes @ joint.end_site))
    foreign = bvh.BvhMotion(joints, ours.frame_time, np.zeros((ours.n_frames, 3 + 27 * 3)))
    bvh.write_bvh(path, bvh.set_local_rotations(foreign, local))


@pytest.mark.parametrize("left", [False, True])
def test_another_tools_hand_bvh_reads_as_the_same_pose(tmp_path, left):
    motion = HandMotion(np.arange(40) / 30, _valid_angles(40, seed=4), left)
    _foreign_bvh(motion, tmp_path / "foreign.bvh", left)
    back = load_motion(tmp_path / "foreign.bvh")
    assert back.left_hand == left and back.meta["bvh_joints_matched"] == 27
    # compare poses (rotation matrices), not Euler numbers, which are ambiguous at 90 degrees flexion
    np.testing.assert_allclose(euler_to_matrix(back.angles), euler_to_matrix(motion.angles), atol=1e-5)
    np.testing.assert_allclose(back.times, motion.times, atol=1e-6)


def test_a_hand_bvh_without_palm_tips_and_metacarpals_still_reads(tmp_path):
    """Such files (e.g. Mixamo rigs) fold the missing joints' rotations into the next joint."""
    text = _hand_text_without(["palm", "thumb_tip", "index_metacarpal", "middle_metacarpal",
                               "ring_metacarpal", "little_metacarpal"])
    path = tmp_path / "sparse.bvh"
    path.write_text(text)
    back = load_motion(path)
    assert back.meta["bvh_joints_matched"] == 21 and len(back) == 2
    np.testing.assert_allclose(back.angles[:, [2, 6, 7, 12, 17, 22]], 0.0, atol=1e-9)


def _hand_text_without(dropped):
    keep = [j for j in JOINT_NAMES if j not in dropped]
    from glove_io.skeleton import PARENTS, REST_OFFSETS_MM

    rest = np.zeros((27, 3))
    for j, p in enumerate(PARENTS):
        rest[j] = REST_OFFSETS_MM[j] + (rest[p] if p >= 0 else 0)
    joints = []
    for name in keep:
        j = JOINT_NAMES.index(name)
        p = PARENTS[j]
        while p >= 0 and JOINT_NAMES[p] in dropped:
            p = PARENTS[p]
        parent = keep.index(JOINT_NAMES[p]) if p >= 0 else -1
        offset = rest[j] - (rest[p] if p >= 0 else 0)
        joints.append(bvh.BvhJoint(name.replace("little", "Pinky").title().replace("_", ""), parent, offset,
                                   ("Zrotation", "Xrotation", "Yrotation")))
    return bvh.format_bvh(bvh.BvhMotion(joints, 1 / 30, np.zeros((2, len(joints) * 3))))


@pytest.mark.parametrize("name,expected", [
    ("mixamorig:RightHandIndex1", ("index_proximal", "right")),
    ("index_01_r", ("index_proximal", "right")),
    ("Left_Thumb_CMC", ("thumb_metacarpal", "left")),
    ("LeftHandPinky3", ("little_distal", "left")),
    ("RightInHandMiddle", ("middle_metacarpal", "right")),
    ("Ring-Intermediate", ("ring_intermediate", "")),
    ("lowerarm_l", ("elbow", "left")),
    ("Hips", (None, "")),
])
def test_common_joint_name_aliases(name, expected):
    assert canonical_joint(name) == expected


def test_csv_import_takes_columns_in_any_order_with_extra_columns_and_comments(tmp_path):
    motion = HandMotion(np.arange(5) / 50 + 2.0, _valid_angles(5))
    order = np.random.default_rng(1).permutation(len(HEADER))
    names = ["label", *[HEADER[i] for i in order]]
    table = np.column_stack([motion.times, motion.flat])
    lines = ["# exported by another tool", ",".join(names)]
    lines += [",".join(["x", *(f"{row[i]:.6f}" for i in order)]) for row in table]
    path = tmp_path / "other.csv"
    path.write_text("\n".join(lines) + "\n\n")
    back = read_csv(path)
    np.testing.assert_allclose(back.times, motion.times, atol=1e-9)
    np.testing.assert_allclose(back.angles, motion.angles, atol=1e-6)


def test_uneven_frames_are_resampled_for_bvh_and_keep_their_duration(tmp_path):
    times = np.cumsum(np.r_[0, np.full(30, 0.01), 0.2, np.full(30, 0.01)])  # a 0.2 s dropout
    angles = np.zeros((len(times), 27, 3))
    angles[:, 1, 0] = times * 100  # wrist flexion grows linearly: resampling keeps it exact
    save_motion(tmp_path / "gap.bvh", HandMotion(times, angles))
    back = load_motion(tmp_path / "gap.bvh")
    assert len(back) == len(times) and abs(back.duration - (times[-1] - times[0])) < 1e-6
    np.testing.assert_allclose(back.angles[:, 1, 0], back.times * 100, atol=1e-3)
