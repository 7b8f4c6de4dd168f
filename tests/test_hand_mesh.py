"""The solid hand's geometry follows the skeleton's own joints (numpy only, no GL needed)."""

from __future__ import annotations

import numpy as np

from glove_io.skeleton import N_JOINTS, forward_kinematics
from gui.hand_mesh import BONE_PAIRS, BONE_RADII, FACES, KNUCKLES, N_VERTICES, SIDES, HandMesh


def _pose(flexion: float) -> np.ndarray:
    pose = np.zeros((N_JOINTS, 3))
    pose[3:, 0] = flexion
    return pose


def test_bones_are_tubes_around_the_skeletons_bones():
    mesh = HandMesh()
    pose = _pose(45.0)
    mesh.update(pose)
    joints = forward_kinematics(pose)
    rings = mesh.vertices[: len(BONE_PAIRS) * 2 * SIDES].reshape(len(BONE_PAIRS), 2, SIDES, 3)
    np.testing.assert_allclose(rings[:, 0].mean(axis=1), joints[BONE_PAIRS[:, 0]], atol=1e-3)
    np.testing.assert_allclose(rings[:, 1].mean(axis=1), joints[BONE_PAIRS[:, 1]], atol=1e-3)
    radius = np.linalg.norm(rings[:, 0] - joints[BONE_PAIRS[:, 0]][:, None], axis=2)
    np.testing.assert_allclose(radius, np.repeat(BONE_RADII[:, :1], SIDES, axis=1), rtol=1e-4)


def test_topology_is_fixed_and_vertices_rewritten_in_place():
    mesh = HandMesh()
    buffer = mesh.vertices
    mesh.update(_pose(80.0), left_hand=True)
    assert mesh.vertices is buffer and mesh.vertices.shape == (N_VERTICES, 3)
    assert np.isfinite(mesh.vertices).all()
    assert FACES.min() == 0 and FACES.max() == N_VERTICES - 1
    knuckles = mesh.vertices[len(BONE_PAIRS) * 2 * SIDES:][: len(KNUCKLES) * 18].reshape(len(KNUCKLES), 18, 3)
    np.testing.assert_allclose(knuckles.mean(axis=1), forward_kinematics(_pose(80.0), True)[KNUCKLES],
                               atol=1e-3)
