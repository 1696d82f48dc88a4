"""The synthetic speaker: renderer, ground truth and determinism."""

import numpy as np
import pytest

from talkinghead.corpus import articulation as art
from talkinghead.corpus.arctic import arctic_alignments, arctic_prompts
from talkinghead.corpus.synthetic import SpeakerFace, SpeakerRenderer, SyntheticSpeaker, utterance_rng


@pytest.fixture(scope="module")
def face():
    return SpeakerFace.builtin()


def test_builtin_face_is_a_real_photo_with_landmarks(face):
    h, w = face.image.shape[:2]
    assert (w, h) == (360, 288) and face.image.dtype == np.uint8
    assert face.landmarks.shape == (68, 2)
    # landmarks lie on the face: eyes above the nose tip above the mouth above the chin
    lm = face.landmarks
    assert lm[36:48, 1].mean() < lm[33, 1] < lm[48:68, 1].mean() < lm[8, 1]
    # a photograph has rich texture (not a flat cartoon): many distinct colours, strong local variation
    assert len(np.unique(face.image.reshape(-1, 3), axis=0)) > 10000


def test_prompts_and_shipped_alignments():
    p = arctic_prompts()
    a = arctic_alignments()
    assert len(p) == 593 and p[0][0] == "arctic_a0001" and p[-1][0] == "arctic_a0593"
    assert set(a) == {i for i, _ in p}
    assert a["arctic_a0001"].phones[0] == "pau"


@pytest.mark.parametrize("step", [1, 2])
def test_neutral_shape_reproduces_the_photo(face, step):
    r = SpeakerRenderer(face, mouth_interior=False, map_step=step)
    out = r.render(face.landmarks)
    assert np.array_equal(out, face.image)


def test_warp_moves_the_texture_with_the_landmarks(face):
    """Open the jaw: the chin's texture must follow the chin landmark."""
    r = SpeakerRenderer(face, mouth_interior=False, map_step=1)
    p = np.zeros((1, art.P))
    p[0, art._J] = 1.0
    shape = art.landmarks_from_params(p, face.landmarks)[0]
    out = r.render(shape).astype(np.float64)
    src = face.image.astype(np.float64)
    dy = int(round(shape[8, 1] - face.landmarks[8, 1]))
    assert dy >= 10
    x, y = np.round(face.landmarks[8]).astype(int)

    # the band of skin just above the chin point reappears ~dy lower (best-matching shift)
    band = src[y - 6:y, x - 8:x + 9]
    errs = [np.abs(out[y - 6 + k:y + k, x - 8:x + 9] - band).mean() for k in range(0, dy + 12)]
    assert abs(int(np.argmin(errs)) - dy) <= 2
    assert min(errs) < 0.5 * errs[0]
    # the forehead is untouched
    assert np.array_equal(out[:40], src[:40])


def test_face_too_close_to_the_border_is_refused(face):
    from talkinghead.errors import CorpusError

    shifted = SpeakerFace(face.image, face.landmarks + [0, 40], "moved.png")
    with pytest.raises(CorpusError, match="too close to the image border"):
        SpeakerRenderer(shifted)


def test_head_motion_moves_face_not_border(face):
    r = SpeakerRenderer(face, mouth_interior=False)
    M = np.array([[1.0, 0.0, 3.0], [0.0, 1.0, -2.0]])
    out = r.render(face.landmarks, M).astype(np.float64)
    src = face.image.astype(np.float64)
    # on the face: out(x + t) == src(x)
    x0, y0 = np.round(face.landmarks[27]).astype(int)
    a = out[y0 - 2 - 10:y0 - 2 + 10, x0 + 3 - 10:x0 + 3 + 10]
    b = src[y0 - 10:y0 + 10, x0 - 10:x0 + 10]
    assert np.abs(a - b).mean() < 1.0
    # the frame corners (background) stay still
    assert np.abs(out[:5, :5] - src[:5, :5]).mean() < 0.5


def test_trajectory_ground_truth_and_determinism(face):
    al = arctic_alignments()["arctic_a0003"]
    sp = SyntheticSpeaker(face)
    u1 = sp.trajectory(al, rng=utterance_rng(0, 2))
    u2 = sp.trajectory(al, rng=utterance_rng(0, 2))
    u3 = sp.trajectory(al, rng=utterance_rng(1, 2))
    assert np.array_equal(u1.landmarks, u2.landmarks)
    assert not np.allclose(u1.landmarks, u3.landmarks)
    T = u1.n_frames
    assert T == int(np.ceil(al.end * 1e-7 * 25))
    assert u1.landmarks.shape == (T, 68, 2) and u1.params.shape == (T, art.P) and u1.head.shape == (T, 2, 3)
    # landmarks = head motion applied to the pose-free shapes
    assert np.allclose(u1.landmarks, np.einsum("tij,tnj->tni", u1.head[:, :, :2], u1.posefree)
                       + u1.head[:, None, :, 2])
    # the mouth really moves during speech and is closed in the leading silence
    gap = u1.posefree[:, 66, 1] - u1.posefree[:, 62, 1]
    assert gap[:2].max() < 1.0 and gap.max() > 8


def test_frames_stream_and_mouth_interior(face):
    al = arctic_alignments()["arctic_a0002"]
    sp = SyntheticSpeaker(face, head_motion=False, blinks=False)
    u = sp.trajectory(al, rng=utterance_rng(0, 1))
    gap = u.posefree[:, 66, 1] - u.posefree[:, 62, 1]
    t_open = int(np.argmax(gap))
    frames = sp.frames(u)
    first = next(frames)
    assert first.shape == (288, 360, 3) and first.dtype == np.uint8
    frame = sp.renderer.render(u.posefree[t_open], None, u.params[t_open])
    # inside the open mouth, below the teeth, it is dark (cavity), unlike the lips around it
    c = np.round(0.5 * (u.posefree[t_open, 62] + u.posefree[t_open, 66])).astype(int)
    below = frame[c[1] + 1: int(u.posefree[t_open, 66, 1]) - 1, c[0] - 3:c[0] + 4].astype(float)
    lip = frame[int(u.posefree[t_open, 57, 1]) - 2, c[0] - 3:c[0] + 4].astype(float)
    assert below.size and below.mean() < lip.mean()


def test_closed_lips_show_lip_not_a_dark_seam():
    """Closed lips of the built-in speaker: no dark pixel inside the outer-lip polygon (the seam
    of the open photograph's teeth and cavity squeezed to a line read down to luminance 5-18)."""
    import cv2

    from talkinghead.corpus.arctic import arctic_alignments
    from talkinghead.corpus.synthetic import SpeakerRenderer, SyntheticSpeaker

    speaker = SyntheticSpeaker(head_motion=False)
    utt = speaker.trajectory(arctic_alignments()["arctic_a0002"], rng=np.random.default_rng(0))
    closed = np.flatnonzero(utt.posefree[:, 66, 1] - utt.posefree[:, 62, 1] < 0.3)
    assert len(closed) >= 3
    renderer = SpeakerRenderer(speaker.face)
    for k in closed[:4]:
        frame = renderer.render(utt.posefree[k], None, utt.params[k])
        lips = np.zeros(frame.shape[:2], np.uint8)
        cv2.fillPoly(lips, [np.round(utt.posefree[k, 48:60]).astype(np.int32)], 1)
        luminance = frame.astype(float) @ [0.299, 0.587, 0.114]
        assert luminance[lips > 0].min() > 90, k
