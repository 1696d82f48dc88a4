"""3D head pose from a tracked 3D face mesh, and shapes normalised to a frontal view.

The paper normalises "the head pose ... to a fully frontal view" with a 3D head-pose tracker
(Fan et al. 2015, Section 3.2).  Here the tracker's 3D points of every frame (MediaPipe Face Mesh:
x, y in pixels, z a relative depth in the same scale) are fitted rigidly to a *canonical face*:

* :func:`umeyama` — the least-squares similarity ``dst ≈ s R src + t`` between two point sets
  (Umeyama, "Least-squares estimation of transformation parameters between two point patterns",
  IEEE TPAMI 13(4), 1991, Eqs. 34–42; with ``scale=False`` it is Kabsch's rotation, Acta Cryst. A32,
  1976).  The SVD of the cross-covariance gives ``R``; the sign correction ``S = diag(1, 1, -1)``
  when ``det(U) det(V) < 0`` keeps it a rotation, not a reflection.
* :func:`canonical_face` — the speaker's own mean face: the frames aligned to each other by
  :func:`umeyama` on the rigid points (generalised Procrustes), averaged, then turned to a frontal
  view by its own symmetry (:func:`frontal_rotation`: the left-right axis from the mirror pairs of
  the iBUG scheme, the vertical from the nose bridge to the chin).  No outside model is needed.
* :func:`fit_poses` — per frame ``mesh ≈ s R canonical + t`` on the rigid (upper-face) points, and
  :func:`euler_angles` of ``R`` as yaw / pitch / roll in degrees.
* :func:`frontalize` — a frame's 68 points mapped back through its pose, ``q = Rᵀ (p - t) / s``,
  keeping ``(x, y)``: the shape as a frontal camera would see it (for the AAM's shape model);
  :func:`repose` does the inverse with a canonical depth, for re-inserting a predicted frontal shape
  into a background frame with that frame's own pose.

Axes: x to the image right, y down, z away from the camera (MediaPipe: smaller z is nearer), a
right-handed frame.  ``R = Rz(roll) Ry(yaw) Rx(pitch)``.  "Frontal" is a convention: the mirror
pairs' left-right axis parallel to the image x axis and the nose-bridge-to-chin line parallel to the
image y axis (on a real face the chin recedes a little, so a face whose eye-mouth plane faces the
camera reads a few degrees of pitch; the offset is constant for a speaker).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from talkinghead.errors import AAMError

#: iBUG-68 mirror pairs (image-left point, image-right point) and the midline, for the frontal frame.
MIRROR_PAIRS = ((0, 16), (1, 15), (2, 14), (3, 13), (4, 12), (5, 11), (6, 10), (7, 9), (17, 26), (18, 25),
                (19, 24), (20, 23), (21, 22), (36, 45), (37, 44), (38, 43), (39, 42), (40, 47), (41, 46),
                (31, 35), (32, 34), (48, 54), (49, 53), (50, 52), (59, 55), (58, 56), (60, 64), (61, 63),
                (67, 65))
#: Points that move rigidly with the skull (brows, nose, eyes): the ones the pose is fitted on.
RIGID_POINTS = tuple(range(17, 48))
#: Default angle (degrees) past which a frame counts as turned away from the camera.
DEFAULT_MAX_ANGLE = 20.0


def umeyama(src: np.ndarray, dst: np.ndarray, scale: bool = True) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares ``dst ≈ s R src + t`` for point sets ``src, dst (N, 3)`` (Umeyama 1991).

    Returns ``(s, R (3, 3), t (3,))`` with ``det R = +1``; ``scale=False`` fixes ``s = 1`` (Kabsch)."""
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[0] < 3:
        raise AAMError(f"umeyama needs two (N >= 3, D) point sets of one shape, got {src.shape} and {dst.shape}")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    var_s = (xs ** 2).sum() / len(src)                      # Eq. 36: sigma_x^2
    cov = xd.T @ xs / len(src)                               # Eq. 38: Sigma_xy
    U, d, Vt = np.linalg.svd(cov)
    S = np.eye(src.shape[1])
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:             # Eq. 43: a reflection otherwise
        S[-1, -1] = -1
    R = U @ S @ Vt                                           # Eq. 40
    s = float(np.trace(np.diag(d) @ S) / var_s) if scale else 1.0   # Eq. 42
    t = mu_d - s * R @ mu_s                                  # Eq. 41
    return s, R, t


def rotation_matrix(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """``Rz(roll) Ry(yaw) Rx(pitch)`` from angles in degrees ``(3, 3)``."""
    y, p, r = np.radians([yaw, pitch, roll])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    return rz @ ry @ rx


def euler_angles(R: np.ndarray) -> np.ndarray:
    """(yaw, pitch, roll) in degrees of rotations ``R (..., 3, 3)`` -> ``(..., 3)`` (inverse of
    :func:`rotation_matrix` while the yaw stays inside ±90°)."""
    R = np.asarray(R, dtype=np.float64)
    yaw = np.arcsin(np.clip(-R[..., 2, 0], -1, 1))
    pitch = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    roll = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.degrees(np.stack([yaw, pitch, roll], axis=-1))


def frontal_rotation(points68: np.ndarray) -> np.ndarray:
    """The rotation ``R0 (3, 3)`` that turns a face ``points68 (68, 3)`` to face the camera:
    rows ``e_x`` = mean direction image-left -> image-right over :data:`MIRROR_PAIRS`, ``e_y`` = the
    nose bridge (27) -> chin (8) direction made orthogonal to ``e_x``, ``e_z = e_x × e_y``."""
    p = np.asarray(points68, dtype=np.float64)
    ex = np.mean([p[b] - p[a] for a, b in MIRROR_PAIRS], axis=0)
    ex /= np.linalg.norm(ex)
    down = p[8] - p[27]
    ey = down - ex * (down @ ex)
    ey /= np.linalg.norm(ey)
    return np.stack([ex, ey, np.cross(ex, ey)])


@dataclass(frozen=True)
class HeadPoses:
    """Per-frame rigid poses ``mesh ≈ s R canonical + t``: ``scale (T,)``, ``rotation (T, 3, 3)``,
    ``translation (T, 3)``, and the rms residual of the fit on the rigid points ``rms (T,)`` (pixels)."""

    scale: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    rms: np.ndarray

    @property
    def angles(self) -> np.ndarray:
        """(yaw, pitch, roll) degrees per frame ``(T, 3)``."""
        return euler_angles(self.rotation)

    def turned(self, max_angle: float = DEFAULT_MAX_ANGLE) -> np.ndarray:
        """Frames whose yaw or pitch exceeds ``max_angle`` degrees (indices)."""
        return np.flatnonzero(np.abs(self.angles[:, :2]).max(axis=1) > max_angle)

    def arrays(self) -> dict:
        return {"pose_scale": self.scale, "pose_rotation": self.rotation, "pose_translation": self.translation,
                "pose_rms": self.rms}

    @classmethod
    def from_arrays(cls, d) -> "HeadPoses":
        return cls(np.asarray(d["pose_scale"], np.float64), np.asarray(d["pose_rotation"], np.float64),
                   np.asarray(d["pose_translation"], np.float64), np.asarray(d["pose_rms"], np.float64))


def canonical_face(points: np.ndarray, rigid=RIGID_POINTS, iterations: int = 3) -> np.ndarray:
    """The speaker's mean face turned frontal, from tracked 3D points ``(T, 68, 3)`` -> ``(68, 3)``,
    centred on its rigid points, at the frames' mean scale (generalised Procrustes with
    :func:`umeyama`, then :func:`frontal_rotation`)."""
    P = np.asarray(points, dtype=np.float64)
    rigid = list(rigid)
    ref = P[0]
    for _ in range(iterations):
        aligned = []
        for p in P:
            s, R, t = umeyama(p[rigid], ref[rigid])
            aligned.append(s * p @ R.T + t)
        ref = np.mean(aligned, axis=0)
    R0 = frontal_rotation(ref)
    c = ref[rigid].mean(0)
    return (ref - c) @ R0.T


def fit_poses(points: np.ndarray, canonical: np.ndarray, rigid=RIGID_POINTS) -> HeadPoses:
    """Per frame the similarity ``points[t] ≈ s R canonical + t`` on the rigid points:
    ``points (T, 68, 3)``, ``canonical (68, 3)`` -> :class:`HeadPoses`."""
    P = np.asarray(points, dtype=np.float64)
    rigid = list(rigid)
    S, Rs, Ts, rms = [], [], [], []
    for p in P:
        s, R, t = umeyama(canonical[rigid], p[rigid])
        S.append(s)
        Rs.append(R)
        Ts.append(t)
        rms.append(np.sqrt(np.mean(np.sum((s * canonical[rigid] @ R.T + t - p[rigid]) ** 2, axis=1))))
    return HeadPoses(np.array(S), np.stack(Rs), np.stack(Ts), np.array(rms))


def frontalize(points: np.ndarray, poses: HeadPoses) -> np.ndarray:
    """Each frame's points seen frontally: ``q = Rᵀ (p - t) / s`` -> ``(x, y)`` in the canonical
    face's frame (pixels at the mean scale, centred): ``points (T, 68, 3)`` -> ``(T, 68, 2)``."""
    P = np.asarray(points, dtype=np.float64)
    q = np.einsum("tij,tnj->tni", np.transpose(poses.rotation, (0, 2, 1)), P - poses.translation[:, None, :])
    return q[..., :2] / poses.scale[:, None, None]


def repose(frontal: np.ndarray, depth: np.ndarray, scale: float, rotation: np.ndarray,
           translation: np.ndarray) -> np.ndarray:
    """A frontal shape put back into a frame with its pose: ``frontal (N, 2)`` with canonical
    depths ``depth (N,)`` -> image points ``(N, 2)`` = first two of ``s R [x, y, z] + t``."""
    p = np.column_stack([np.asarray(frontal, np.float64), np.asarray(depth, np.float64)])
    return (scale * p @ np.asarray(rotation).T + translation)[:, :2]
