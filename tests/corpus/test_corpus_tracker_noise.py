"""The tracker landmark-noise model (talkinghead.corpus.tracker_noise) and the paper preset's corpus."""

import json
from pathlib import Path

import numpy as np
import pytest

from talkinghead.aam.landmarks import read_landmark_sequence
from talkinghead.corpus.build import TRUTH_FORMAT, synthesize_corpus
from talkinghead.corpus.format import Corpus
from talkinghead.corpus.synthetic import SpeakerFace
from talkinghead.corpus.presets import PRESETS, SpeakerOptions, parse_landmark_noise, speaker_options
from talkinghead.corpus.tracker_noise import (BUILTIN, GROUPS, TrackerNoiseModel, filtered_ar1_moments,
                                              highpass_kernel, inter_ocular, load_model, read_tracked_clips,
                                              residuals, solve_ar1)
from talkinghead.fileio import load_npz

REPO = Path(__file__).resolve().parents[2]
FIXTURE = REPO / "tests" / "data" / "faces" / "grid_landmarks.npz"


def test_fixture_holds_the_grid_pts_files(grid_dir):
    names, seqs = read_tracked_clips([FIXTURE])
    assert len(names) == 11 and all(s.shape == (75, 68, 2) for s in seqs)
    for clip in ("bbaf2n", "lbax4n", "id2_vcd_swwp2s"):
        assert np.array_equal(seqs[names.index(clip)], read_landmark_sequence(grid_dir / clip))


def test_refit_from_the_fixture_gives_the_shipped_model():
    _, seqs = read_tracked_clips([FIXTURE])
    fit = TrackerNoiseModel().fit(seqs).to_json()
    shipped = json.loads(BUILTIN.read_text())
    assert shipped["n_sequences"] == 11 and shipped["n_frames"] == 825
    for g in GROUPS:
        for k, v in shipped["groups"][g].items():
            assert fit["groups"][g][k] == pytest.approx(v, abs=2e-6), (g, k)
    # the fitted sizes are tracker-like: a few tenths of a pixel to ~2 px on a 65-px inter-ocular face
    for g, p in load_model().groups_.items():
        assert 0.001 < np.hypot(p["sigma_common"], p["sigma_point"]) < 0.05, g


def test_the_fit_undoes_the_smoother_exactly():
    """AR(1) noise of known (σ, ρ) on a still face is recovered through residual + moment inversion."""
    rng = np.random.default_rng(3)
    from talkinghead.corpus.articulation import ar1_noise

    sigma, rho = 0.8, 0.5
    x = ar1_noise(200_000, 1, sigma, rho, rng)[:, 0]
    r = residuals(x)
    h = highpass_kernel()
    v, c = float((r ** 2).mean()), float((r[1:] * r[:-1]).mean() / (r ** 2).mean())
    assert c == pytest.approx(filtered_ar1_moments(rho, h)[1], abs=0.01)
    s_hat, r_hat, at_bound = solve_ar1(v, c, h)
    assert r_hat == pytest.approx(rho, abs=0.03) and s_hat == pytest.approx(sigma, rel=0.03) and not at_bound
    # a whole model: common + per-point parts of each group
    face = np.zeros((68, 2))
    face[:, 0] = np.arange(68)
    m = TrackerNoiseModel()
    m.groups_ = {g: {"sigma_common": 0.01, "rho_common": 0.3, "sigma_point": 0.02, "rho_point": 0.6}
                 for g in GROUPS}
    seqs = [face + m.sample(400, 1.0, rng) for _ in range(20)]
    for s in seqs:
        s[:, 45, 0], s[:, 36, 0] = 1.0, 0.0  # unit inter-ocular distance, no noise on it
    est = TrackerNoiseModel().fit(seqs).groups_
    for g in ("jaw", "nose", "outer_lip"):
        assert est[g]["sigma_point"] == pytest.approx(0.02, rel=0.1)
        assert est[g]["rho_point"] == pytest.approx(0.6, abs=0.08)
        assert est[g]["sigma_common"] == pytest.approx(0.01, rel=0.25)


def test_bad_model_files_are_refused(tmp_path):
    from talkinghead.errors import TalkingHeadError

    p = tmp_path / "m.json"
    p.write_text(json.dumps({"format": "other", "version": 1}))
    with pytest.raises(TalkingHeadError, match="not a talkinghead-tracker-noise"):
        load_model(p)


def test_preset_and_options():
    p = speaker_options("paper")
    assert p == SpeakerOptions(**PRESETS["paper"]) and p.landmark_noise == "tracker" and p.prosody
    assert speaker_options("paper", landmark_noise="none", tail=0.0).tail == 0.0
    assert speaker_options(None) == SpeakerOptions()
    assert parse_landmark_noise("0.5") == 0.5 and parse_landmark_noise("Tracker") == "tracker"
    for bad in ("loud", "-1", "nan"):
        with pytest.raises(ValueError):
            parse_landmark_noise(bad)
    with pytest.raises(ValueError, match="unknown preset"):
        speaker_options("film")
    with pytest.raises(ValueError, match="not both"):
        SpeakerOptions(landmark_noise="tracker", tracker="mediapipe")


def test_cli_preset_with_utterances_and_overrides():
    from talkinghead.cli import build_parser
    from talkinghead.corpus.cli import speech_from_args

    a = build_parser().parse_args(["corpus", "synth", "-o", "x", "--preset", "paper", "--utterances", "5",
                                   "--landmark-noise", "0.5", "--no-prosody"])
    s = speech_from_args(a)
    assert a.utterances == 5 and s.duration_stretch == PRESETS["paper"]["duration_stretch"]
    assert s.landmark_noise == "0.5" and s.prosody is False
    with pytest.raises(SystemExit):
        build_parser().parse_args(["corpus", "synth", "-o", "x", "--landmark-noise", "lots"])


def test_full_preset_frame_count_is_the_papers():
    """All 593 prompts with the preset's timing (the shipped timings, seed 0): 81,974 ± 15 %."""
    from talkinghead.corpus.arctic import arctic_alignments, arctic_prompts
    from talkinghead.corpus.build import timing_rng
    from talkinghead.corpus.timing import apply_timing
    from talkinghead.labels import frame_count

    timing = speaker_options("paper").timing
    als = arctic_alignments()
    total = sum(frame_count(apply_timing(als[uid], timing.draw(timing_rng(0, i))).phone_level(), 25.0)
                for i, (uid, _) in enumerate(arctic_prompts()))
    assert 0.85 * 81974 <= total <= 1.15 * 81974
    assert total > 1.5 * 46306  # the plain prompts' count


@pytest.fixture(scope="module")
def paper_corpus(tmp_path_factory):
    """Two utterances with the paper preset (shipped timings), one still head so only the noise moves
    the landmarks off the truth."""
    root = tmp_path_factory.mktemp("paper") / "c"
    synthesize_corpus(root, n_utterances=2, seed=5, use_festival=False, jobs=1, progress=False,
                      speech=speaker_options("paper"))
    return root


def test_tracker_noise_statistics_and_exact_truth(paper_corpus):
    c = Corpus.open(paper_corpus, validate="full")
    model = load_model()
    iod = inter_ocular(SpeakerFace.builtin().landmarks)
    noise, exact_all = [], []
    for u in c:
        truth, meta = load_npz(paper_corpus / u.extra["truth"], TRUTH_FORMAT, 1)
        exact = truth["landmarks"]
        # the truth is exact: the head motion applied to the pose-free shape, and what was rendered
        recon = np.einsum("tij,tnj->tni", truth["head"][:, :, :2], truth["posefree"]) + truth["head"][:, None, :, 2]
        assert np.allclose(exact, recon)
        assert meta["landmark_noise"].startswith("tracker model")
        noise.append(u.load_landmarks() - exact)
        exact_all.append(exact)
    e = np.concatenate(noise)  # (T, 68, 2)
    assert len(e) > 250
    for g, (a, b) in GROUPS.items():
        p = model.groups_[g]
        var_c, var_p = p["sigma_common"] ** 2, p["sigma_point"] ** 2
        sd = np.sqrt(var_c + var_p) * iod
        x = e[:, a:b].reshape(len(e), -1)
        assert x.std() == pytest.approx(sd, rel=0.25), g
        # frame-to-frame correlation of the sum of the two AR(1) parts
        lag1 = (var_c * p["rho_common"] + var_p * p["rho_point"]) / (var_c + var_p)
        seg = [n[:, a:b].reshape(len(n), -1) for n in noise]
        got = sum((s[1:] * s[:-1]).sum() for s in seg) / sum((s[:-1] ** 2).sum() for s in seg)
        assert got == pytest.approx(lag1, abs=0.12), g


def test_preset_timing_and_rest(paper_corpus):
    c = Corpus.open(paper_corpus)
    for u in c:
        truth, _ = load_npz(paper_corpus / u.extra["truth"], TRUTH_FORMAT, 1)
        al = u.load_alignment()
        assert al.segments[0].phone == "pau" and al.segments[-1].phone == "pau"
        lead = int(al.segments[0].end / 1e7 * 25)
        assert lead >= 0.6 * 0.5 * 25  # the lead-in silence
        # the mouth is at rest in the silence before the speech: jaw near its rest target, lips closed
        quiet = truth["params"][:max(lead - 5, 1)]
        assert quiet[:, 0].max() < 0.2 and quiet[:, 1].max() < 0.15
    # the stretched speech is ~1.4 times the voice's own
    from talkinghead.corpus.arctic import arctic_alignments

    plain = arctic_alignments()["arctic_a0001"]
    al = c["arctic_a0001"].load_alignment()
    speech = [s for s in al.segments if s.phone != "pau"]
    speech0 = [s for s in plain.segments if s.phone != "pau"]
    ratio = (speech[-1].end - speech[0].start) / (speech0[-1].end - speech0[0].start)
    assert ratio == pytest.approx(PRESETS["paper"]["duration_stretch"], rel=0.25)


def test_iid_pixel_noise(tmp_path):
    synthesize_corpus(tmp_path / "c", ids=["arctic_a0003"], seed=1, use_festival=False, jobs=1, progress=False,
                      speech=SpeakerOptions(landmark_noise="0.5"), head_motion=False)
    c = Corpus.open(tmp_path / "c")
    u = c["arctic_a0003"]
    truth, _ = load_npz(tmp_path / "c" / u.extra["truth"], TRUTH_FORMAT, 1)
    e = u.load_landmarks() - truth["landmarks"]
    assert e.std() == pytest.approx(0.5, rel=0.05) and abs(np.corrcoef(e[1:].ravel(), e[:-1].ravel())[0, 1]) < 0.05


def test_mediapipe_tracker_option_says_what_to_install(tmp_path):
    try:
        import mediapipe  # noqa: F401
        pytest.skip("mediapipe is installed")
    except ImportError:
        pass
    from talkinghead.errors import MissingDependencyError

    with pytest.raises(MissingDependencyError, match=r"\[tracker\]"):
        synthesize_corpus(tmp_path / "m", n_utterances=1, use_festival=False, jobs=1, progress=False,
                          speech=SpeakerOptions(tracker="mediapipe"))
    assert not (tmp_path / "m").exists()


def test_a_tracker_on_the_rendered_frames_gives_the_stored_landmarks(tmp_path, monkeypatch):
    """--tracker NAME: the tracker sees the very frames written to the video; truth/ stays exact
    (a stand-in tracker here, since mediapipe is an optional extra)."""
    import talkinghead.corpus.trackers as trackers
    from talkinghead.video import read_frames

    seen = []

    class Recorder:
        def check_available(self):
            pass

        def track(self, frames, source=""):
            frames = list(frames)
            seen.append(np.stack(frames))
            return np.full((len(frames), 68, 2), 7.0)

    monkeypatch.setattr(trackers, "get_tracker", lambda name: Recorder())
    synthesize_corpus(tmp_path / "c", ids=["arctic_a0005"], use_festival=False, jobs=1, progress=False,
                      speech=SpeakerOptions(tracker="mediapipe"), video_format="frames")
    c = Corpus.open(tmp_path / "c")
    u = c["arctic_a0005"]
    assert np.all(u.load_landmarks() == 7.0)
    assert np.array_equal(read_frames(u.video), seen[0])
    truth, meta = load_npz(tmp_path / "c" / u.extra["truth"], TRUTH_FORMAT, 1)
    assert meta["landmark_noise"] == "tracker mediapipe" and np.ptp(truth["landmarks"][:, 57, 1]) > 1.0
