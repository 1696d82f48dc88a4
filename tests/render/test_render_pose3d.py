"""A 3D-pose AAM on a real tracked GRID clip: its shapes are frontal, and the renderer puts a frame's
own reconstructed lower face back into that frame with the frame's own 3D pose."""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mediapipe")
pytest.importorskip("pocketsphinx")

GRID = Path(__file__).resolve().parents[1] / "data" / "faces" / "grid"
CLIP = "id2_vcd_swwp2s"


@pytest.fixture(scope="module")
def tracked_corpus(tmp_path_factory):
    from talkinghead.corpus.ingest import ingest

    out = tmp_path_factory.mktemp("pose3d") / "c"
    ingest([GRID / f"{CLIP}.mpg"], out, transcripts="set white with p two soon", tracker="mediapipe")
    return out


def test_a_3d_pose_aam_reinserts_each_frame_with_its_own_pose(tracked_corpus):
    from talkinghead.corpus.features import build_aam, project_utterance
    from talkinghead.corpus.format import Corpus
    from talkinghead.render import Background, Renderer
    from talkinghead.render.renderer import reconstruct_batch
    from talkinghead.video import read_frames

    c = Corpus.open(tracked_corpus)
    u = c[CLIP]
    aam = build_aam(c, "train", sample=None, n_shape=None, n_texture=None, n_appearance=None,
                    shape_energy=0.999, texture_energy=0.98, appearance_energy=0.999)
    assert aam.pose_mode_ == "3d"
    V = project_utterance(u, aam)
    pose = u.load_pose3d()
    lm = u.load_landmarks()
    bg = Background(read_frames(u.video), lm, fps=25.0, scheme="ibug68", pose3d=pose)
    r = Renderer(aam, bg)
    shapes, _ = reconstruct_batch(aam, V)
    err = np.array([np.linalg.norm(r.target_shape(shapes[t], t) - lm[t, aam.model_indices_], axis=1).mean()
                    for t in range(len(V))])
    assert err.mean() < 1.0, err.mean()  # the frame's own face lands on its own points
    # a frontal shape put into a frame turned by 10 more degrees of yaw moves as that rotation says
    from talkinghead.aam.pose3d import repose, rotation_matrix

    turned = pose["rotation"][0] @ rotation_matrix(10, 0, 0)
    front = r.poses_[0].inverse().apply(shapes[0])
    depth = pose["depth"][0][aam.model_indices_]
    a = repose(front, depth, pose["scale"][0], pose["rotation"][0], pose["translation"][0])
    b = repose(front, depth, pose["scale"][0], turned, pose["translation"][0])
    width = np.ptp(a[:, 0])
    assert 0.95 * np.cos(np.radians(10)) < np.ptp(b[:, 0]) / width < 1.02
