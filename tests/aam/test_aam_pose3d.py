"""3D head pose: Umeyama's similarity, the speaker's frontal canonical face, angles recovered from a
synthetic 3D face turned by known rotations."""

import numpy as np
import pytest

from talkinghead.aam.pose3d import (MIRROR_PAIRS, canonical_face, euler_angles, fit_poses, frontalize, repose,
                                    rotation_matrix, umeyama)
from talkinghead.errors import AAMError

#: Tolerance on recovered yaw / pitch / roll (degrees) with 0.3 px of landmark noise on a face ~130 px wide.
TOLERANCE_DEG = 1.0


def symmetric_face():
    """A mirror-symmetric 3D face (68, 3): the built-in speaker's 2D points symmetrised about their
    midline, with a depth that brings the midline (nose) forward and the sides back (pixels); the
    depth depends on x only, so the nose-bridge-to-chin line is upright: pitch 0 by the convention
    of :func:`~talkinghead.aam.pose3d.frontal_rotation`."""
    from talkinghead.corpus.synthetic import SpeakerFace

    p = np.asarray(SpeakerFace.builtin().landmarks, dtype=np.float64)
    p = p - p[list(range(17, 48))].mean(0)
    q = p.copy()
    for a, b in MIRROR_PAIRS:
        y = (p[a, 1] + p[b, 1]) / 2
        x = (p[b, 0] - p[a, 0]) / 2
        q[a], q[b] = (-x, y), (x, y)
    mid = [i for i in range(68) if all(i not in pr for pr in MIRROR_PAIRS)]
    q[mid, 0] = 0.0
    x2 = q[:, 0] ** 2 / (q[:, 0] ** 2).max()
    z = -25 * np.exp(-8 * x2) + 35 * x2
    return np.column_stack([q, z])


def test_umeyama_recovers_a_similarity_and_never_reflects():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(30, 3))
    R = rotation_matrix(30, -10, 5)
    s, R2, t = umeyama(src, 2.5 * src @ R.T + [1, 2, 3])
    assert s == pytest.approx(2.5) and np.allclose(R2, R) and np.allclose(t, [1, 2, 3])
    mirrored = src * [-1, 1, 1]
    _, Rm, _ = umeyama(src, mirrored)
    assert np.linalg.det(Rm) == pytest.approx(1.0)
    with pytest.raises(AAMError):
        umeyama(src[:2], src[:2])


def test_euler_angles_invert_rotation_matrix():
    for a in [(10, -20, 5), (-35, 12, -8), (0, 0, 0)]:
        assert np.allclose(euler_angles(rotation_matrix(*a)), a)


def test_known_rotations_are_recovered_within_tolerance():
    rng = np.random.default_rng(1)
    face = symmetric_face()
    T = 40
    truth = np.column_stack([25 * np.sin(np.linspace(0, 3, T)), 12 * np.cos(np.linspace(0, 5, T)),
                             8 * np.sin(np.linspace(0, 7, T))])
    pts = np.stack([1.3 * face @ rotation_matrix(*a).T + [180, 140, 0] for a in truth])
    pts += rng.normal(scale=0.3, size=pts.shape)
    canon = canonical_face(pts)
    poses = fit_poses(pts, canon)
    err = np.abs(poses.angles - truth)
    assert err.max() < TOLERANCE_DEG, err.max(axis=0)
    assert np.allclose(poses.scale, poses.scale.mean(), rtol=0.02)
    # frontalised, every frame is the same face (up to the noise), and repose inverts it
    front = frontalize(pts, poses)
    assert np.abs(front - front.mean(0)).max() < 2.0
    depth = ((pts[5] - poses.translation[5]) @ poses.rotation[5])[:, 2] / poses.scale[5]
    back = repose(front[5], depth, poses.scale[5], poses.rotation[5], poses.translation[5])
    assert np.abs(back - pts[5, :, :2]).max() < 1e-9
    # the frames turned past 20 degrees (yaw or pitch) are the ones the truth says, away from the edge
    clear = np.abs(np.abs(truth[:, :2]).max(1) - 20.0) > TOLERANCE_DEG
    turned = set(poses.turned(20.0).tolist())
    assert {t for t in range(T) if clear[t] and t in turned} == \
        {t for t in range(T) if clear[t] and np.abs(truth[t, :2]).max() > 20.0} != set()
