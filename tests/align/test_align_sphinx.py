"""pocketsphinx forced alignment of real GRID clips: words against the GRID word alignment, pauses,
the mismatch that refuses another sentence's transcript, audio at other rates, out-of-dictionary words."""

import numpy as np
import pytest

from talkinghead.align import SAMPLE_RATE, align_clip, grid_transcript, speech_samples
from talkinghead.align.sphinx import FRAME_UNITS
from talkinghead.errors import AlignmentError
from talkinghead.labels import ARPABET, read_alignment
from talkinghead.labels.alignment import scale_alignment

pytest.importorskip("pocketsphinx")

CLIP = "id2_vcd_swwp2s"


def test_grid_clip_words_agree_with_the_grid_word_alignment(grid_dir, aligner):
    r = align_clip(grid_dir / f"{CLIP}.mpg", grid_transcript(CLIP), aligner)
    ref = scale_alignment(read_alignment(grid_dir / f"{CLIP}.align"), 400)  # 1/25 ms -> 100 ns
    ref_words = [s for s in ref.segments if s.phone != "sil"]
    assert [w.phone for w in r.alignment.words] == [w.phone for w in ref_words]
    err_ms = np.array([[abs(a.start - b.start), abs(a.end - b.end)]
                       for a, b in zip(r.alignment.words, ref_words)]) / 1e4
    # measured: mean 25 ms, max 50 ms (docs/real-data.md); 10 ms frames, GRID's own HTK alignment
    assert err_ms.mean() < 35 and err_ms.max() <= 60, err_ms
    # phones of the corpus set, silence at both ends, 10 ms grid, the whole audio covered
    assert all(s.phone in ARPABET.phones for s in r.alignment.segments)
    assert r.alignment.segments[0].phone == "sil" and r.alignment.segments[-1].phone == "sil"
    assert all(s.start % FRAME_UNITS == 0 for s in r.alignment.segments)
    assert r.alignment.end == r.n_frames * FRAME_UNITS
    assert r.mismatch < 13.0  # its own transcript fits


def test_a_pause_inside_the_sentence_is_found(grid_dir, aligner):
    """Two clips spoken one after the other with 0.6 s of silence between them: one sil segment
    inside, between the last word of the first and the first word of the second."""
    a = speech_samples(grid_dir / f"{CLIP}.mpg")
    b = speech_samples(grid_dir / "bbaf2n.mpg")
    cut_a, cut_b = a[int(0.45 * SAMPLE_RATE):int(2.3 * SAMPLE_RATE)], b[int(0.8 * SAMPLE_RATE):]
    pcm = np.concatenate([cut_a, np.zeros(int(0.6 * SAMPLE_RATE), np.int16), cut_b])
    words = (grid_transcript(CLIP) + " " + grid_transcript("bbaf2n")).split()
    r = aligner.align(pcm, words, "two.wav")
    assert r.pauses >= 1
    soon, bin_ = r.alignment.words[5], r.alignment.words[6]
    gap = [s for s in r.alignment.segments if s.phone == "sil" and soon.end <= s.start and s.end <= bin_.start]
    assert gap and sum(s.duration for s in gap) / 1e7 > 0.4


def test_another_sentence_is_refused_naming_the_clip_and_the_mismatch(grid_dir, aligner):
    with pytest.raises(AlignmentError, match=rf"^\S*{CLIP}\.mpg: the transcript does not fit the audio") as e:
        align_clip(grid_dir / f"{CLIP}.mpg", grid_transcript("lbax4n"), aligner)
    assert "\n" not in str(e.value)


def test_audio_at_another_rate_and_channel_count_aligns_the_same(grid_dir, aligner, tmp_path):
    from talkinghead.video import read_audio, write_wav

    wave, sr = read_audio(grid_dir / f"{CLIP}.mpg", sr=44100)
    stereo = np.stack([wave if wave.ndim == 1 else wave.mean(1)] * 2, axis=1) * 0.5
    write_wav(tmp_path / "s.wav", stereo, 44100)
    a = align_clip(grid_dir / f"{CLIP}.mpg", grid_transcript(CLIP), aligner)
    b = align_clip(grid_dir / f"{CLIP}.mpg", grid_transcript(CLIP), aligner, audio=tmp_path / "s.wav")
    assert [w.phone for w in a.alignment.words] == [w.phone for w in b.alignment.words]
    diffs = [abs(x.start - y.start) / 1e4 for x, y in zip(a.alignment.words, b.alignment.words)]
    assert max(diffs) <= 20, diffs


def test_a_clip_without_audio_is_a_one_line_error(grid_dir, tmp_path):
    from talkinghead.video import read_frames, write_video

    silent = tmp_path / "silent.mp4"
    write_video(silent, read_frames(grid_dir / "bbaf2n.mpg")[:10], fps=25)
    with pytest.raises(AlignmentError, match=r"^\S*silent\.mp4: no audio track to align") as e:
        speech_samples(silent)
    assert "\n" not in str(e.value)


def test_unknown_words_need_festival(grid_dir, monkeypatch):
    from talkinghead.align import PocketsphinxAligner
    from talkinghead.labels.tts import festival_available

    words = "set white with p two zorblaxen".split()
    pcm = speech_samples(grid_dir / f"{CLIP}.mpg")
    if festival_available():
        r = PocketsphinxAligner(max_mismatch=None).align(pcm, words, "c.mpg")
        assert list(r.festival_words) == ["zorblaxen"] and r.alignment.words[-1].phone == "zorblaxen"
    monkeypatch.setenv("TALKINGHEAD_FESTIVAL", "/nonexistent/festival")  # Festival absent
    with pytest.raises(AlignmentError, match=r"^c\.mpg: words not in the pronunciation dictionary \(CMUdict\): "
                       r"\['zorblaxen'\]; install Festival") as e:
        PocketsphinxAligner().align(pcm, words, "c.mpg")
    assert "\n" not in str(e.value)
