"""talkinghead.stream: frames come out while the input is still arriving, they equal the
whole-utterance synthesis of the same network, and alignment lines become label frames as soon as
they are final."""

import time
from pathlib import Path

import numpy as np
import pytest

from talkinghead.aam import AAM
from talkinghead.corpus.features import LabelSettings
from talkinghead.corpus.synthetic import SyntheticSpeaker
from talkinghead.errors import AlignmentError
from talkinghead.labels import encode, frame_count, label_dim, read_alignment
from talkinghead.nn import Network
from talkinghead.nn.gradcheck import randomize_parameters
from talkinghead.nn.modelio import Model, Normaliser
from talkinghead.render import Background
from talkinghead.stream import StreamingSynthesizer, StreamStats, label_frames_from_alignment
from talkinghead.stream.run import parse_lab_lines, stream

DATA = Path(__file__).resolve().parents[1] / "data" / "labels"
N_IN = label_dim()


def _model(n_out, chunk=1, lookahead=2, seed=0):
    net = Network.from_topology("FBB", N_IN, 8, n_out, seed=seed, chunk=chunk, lookahead=lookahead,
                                dtype=np.float64)
    randomize_parameters(net, seed=seed, scale=0.3)
    rng = np.random.default_rng(seed)
    nz = Normaliser(inputs=False, targets=True)
    nz.y_mean_, nz.y_std_ = rng.standard_normal(n_out), 1 + rng.random(n_out)
    return Model(net=net, normaliser=nz)


def _labels(T=30, seed=1):
    L = np.zeros((T, N_IN))
    L[np.arange(T), np.random.default_rng(seed).integers(0, N_IN, T)] = 1
    return L


def test_first_frame_out_before_last_label_in():
    model = _model(5)
    L = _labels(30)
    times = {}

    def slow_source():
        for t, row in enumerate(L):
            time.sleep(0.005)
            times[t] = time.perf_counter()
            yield row

    out = []
    for f in StreamingSynthesizer(model).frames(slow_source()):
        out.append((f.index, f.out_time))
    assert [i for i, _ in out] == list(range(30))
    assert out[0][1] < times[29]                         # the first frame left before the last label came
    # frame t leaves once label t + 2 (the lookahead) is in, and before label t + 3 is
    for t, when in out[:-3]:
        assert times[t + 2] <= when < times[t + 3]


def test_input_times_given_by_the_source_start_each_latency():
    """A source whose rows come later than their input (speech) says when each frame's input was in:
    the frame's latency and the stats' run from that time, not from the row's arrival."""
    model = _model(3)
    L = _labels(12)
    inputs: list = []

    def late_rows():
        for row in L:
            inputs.append(time.perf_counter() - 0.5)           # the input was in half a second earlier
            yield row

    stats = StreamStats(25.0, 1, 2)
    frames = list(StreamingSynthesizer(model).frames(late_rows(), stats, input_times=inputs))
    assert [f.label_time for f in frames] == inputs
    assert [f.latency_s for f in frames] == stats.latencies and min(stats.latencies) > 0.5


@pytest.mark.parametrize("chunk,lookahead", [(1, 2), (3, 1), (2, 0)])
def test_stream_equals_whole_utterance_synthesis(chunk, lookahead):
    model = _model(4, chunk, lookahead)
    L = _labels(17)
    stats = StreamStats(25.0, chunk, lookahead)
    V = np.array([f.v for f in StreamingSynthesizer(model).frames(iter(L), stats)])
    np.testing.assert_allclose(V, model.predict([L])[0], rtol=0, atol=1e-10)
    assert stats.n_frames == 17 and len(stats.latencies) == 17 and stats.real_time_factor > 0


def test_a_whole_utterance_model_streams_with_the_default_lookahead(caplog):
    net = Network.from_topology("FBB", N_IN, 8, 3, seed=0)
    s = StreamingSynthesizer(Model(net=net, normaliser=None))
    assert (s.chunk, s.lookahead) == (1, 2)
    assert "trained on whole utterances" in caplog.text


def test_alignment_lines_become_final_label_frames():
    al = read_alignment(DATA / "arctic_a0001_cmu_autolab.lab").phone_level()
    settings = LabelSettings()
    whole = encode(al, frame_count(al, 25), 25, **settings.encode_kwargs())
    got, seen = [], []

    def lines():
        for s in al.segments:
            seen.append(len(got))
            yield f"{s.start} {s.end} {s.phone}\n"

    for row in label_frames_from_alignment(parse_lab_lines(lines()), 25, settings):
        got.append(row)
    np.testing.assert_array_equal(np.array(got), whole)
    assert seen[-1] > 0.8 * len(whole)                   # most frames were out before the last line came
    with pytest.raises(AlignmentError, match="<stdin>:2: expected"):
        list(parse_lab_lines(["0 100 sil", "oops"]))


def test_stream_writes_a_video_from_alignment_lines(tmp_path):
    al = read_alignment(DATA / "arctic_a0001_cmu_autolab.lab").phone_level()
    speaker = SyntheticSpeaker(head_motion=False)
    utt = speaker.trajectory(al, n_frames=12, rng=np.random.default_rng(0))
    frames = list(speaker.frames(utt))
    aam = AAM(n_shape=4, n_texture=4, n_appearance=6).fit(frames, utt.landmarks)
    bg = Background(np.stack(frames), utt.landmarks, scheme=aam.scheme_.name)
    model = _model(aam.n_appearance_)
    lines = [f"{s.start} {s.end} {s.phone}" for s in al.segments]
    r = stream(model, aam, bg, tmp_path / "out.gif", lab_lines=lines)
    assert r.path.exists() and r.n_frames == frame_count(al, 25) == len(r.V)
    assert "latency" in r.stats.summary() and "real-time factor" in r.stats.summary()
