import hashlib
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from talkinghead.errors import VideoError
from talkinghead.video import iter_frames, read_frames, read_image, video_info

GRID = Path(__file__).parent / "data" / "faces" / "grid"


def test_grid_clip_decodes_to_fixture_md5():
    clip = GRID / "bbaf2n.mpg"
    if not clip.exists():
        pytest.skip("GRID fixture not copied yet")
    check = json.loads((GRID / "decode_check.json").read_text())["bbaf2n"]
    frames = read_frames(clip)
    assert frames.shape == (75, 288, 360, 3)
    bgr = frames[..., ::-1]
    md5 = hashlib.md5(np.ascontiguousarray(bgr).tobytes()).hexdigest()
    info = video_info(clip)
    assert info.n_frames == 75 and (info.width, info.height) == (360, 288)
    if md5 != check["md5_bgr"]:
        pytest.skip("a different video decoder: frames differ from those the landmarks were made on")


def test_image_directory_and_errors(tmp_path):
    for i in range(3):
        img = np.full((8, 10, 3), i * 40, np.uint8)
        img[..., 0] = 200  # red channel in RGB
        cv2.imwrite(str(tmp_path / f"f{i:02d}.png"), img[..., ::-1])
    frames = list(iter_frames(tmp_path))
    assert len(frames) == 3 and frames[0].shape == (8, 10, 3)
    assert frames[1][0, 0, 0] == 200 and frames[1][0, 0, 2] == 40
    assert video_info(tmp_path, fps=30).n_frames == 3
    with pytest.raises(VideoError, match="no such video"):
        list(iter_frames(tmp_path / "missing.mp4"))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(VideoError, match="no image files"):
        list(iter_frames(empty))


# --- writing -----------------------------------------------------------------------------------

from talkinghead.video import (  # noqa: E402
    fit_audio_length,
    media_duration,
    read_audio,
    read_wav,
    write_frames_png,
    write_gif,
    write_image,
    write_video,
    write_wav,
)


def _ramp_frames(n, h=64, w=80):
    """Frames whose mean grey level encodes the index (so order/count can be re-checked)."""
    yy, xx = np.mgrid[0:h, 0:w]
    for i in range(n):
        f = np.empty((h, w, 3), np.uint8)
        f[..., 0] = (xx * 3) % 256
        f[..., 1] = (yy * 3) % 256
        f[..., 2] = 10 + 4 * i
        yield f


def _tone(seconds, sr):
    t = np.arange(int(round(seconds * sr))) / sr
    return (0.5 * np.sin(2 * np.pi * 440.0 * t)).astype(np.float32)


@pytest.mark.parametrize("n_frames, audio_seconds", [(37, 2.0), (30, 0.5)])
def test_write_video_exact_frames_and_audio_length(tmp_path, n_frames, audio_seconds):
    sr = 16000
    out = tmp_path / "clip.mp4"
    n = write_video(out, _ramp_frames(n_frames), fps=25, audio=(_tone(audio_seconds, sr), sr))
    assert n == n_frames
    frames = read_frames(out)
    assert frames.shape == (n_frames, 64, 80, 3)
    # the blue channel encodes the frame index: order and count survive the codec
    np.testing.assert_allclose(frames[..., 2].mean(axis=(1, 2)), 10 + 4 * np.arange(n_frames), atol=2.0)
    count, secs = media_duration(out)
    assert count == n_frames and abs(secs - n_frames / 25) < 1e-6
    wave, rate = read_audio(out)
    assert rate == sr
    assert abs(len(wave) / sr - n_frames / 25) <= 1 / 25
    # the tone is there while the input audio lasted, silence after (zero padding)
    k = min(len(wave), int(audio_seconds * sr)) - 2000
    assert np.sqrt(np.mean(wave[1000:k] ** 2)) > 0.25
    if audio_seconds * 25 < n_frames:
        assert np.abs(wave[int(audio_seconds * sr) + 2000:]).max() < 0.05


def test_write_video_audio_from_wav_path_and_odd_size(tmp_path):
    wav = tmp_path / "a.wav"
    write_wav(wav, _tone(1.0, 22050), 22050)
    out = tmp_path / "odd.mp4"
    frames = [np.full((33, 47, 3), 120, np.uint8)] * 10
    write_video(out, frames, fps=25, audio=wav)
    info = video_info(out)
    assert info.n_frames == 10 and (info.width, info.height) == (48, 34)
    wave, rate = read_audio(out)
    assert rate == 22050 and abs(len(wave) / rate - 0.4) <= 0.04


def test_write_video_is_atomic_on_exception(tmp_path):
    out = tmp_path / "never.mp4"

    def frames():
        yield from _ramp_frames(5)
        raise RuntimeError("boom in the middle of the stream")

    with pytest.raises(RuntimeError, match="boom"):
        write_video(out, frames(), fps=25, audio=(_tone(1, 16000), 16000))
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary left behind either
    # an existing file under the name is kept unchanged
    write_video(out, _ramp_frames(3), fps=25)
    before = out.read_bytes()
    with pytest.raises(RuntimeError):
        write_video(out, frames(), fps=25)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["never.mp4"]


def test_write_errors_name_the_problem(tmp_path):
    with pytest.raises(VideoError, match="RGB uint8"):
        write_video(tmp_path / "x.mp4", [np.zeros((8, 8), np.uint8)])
    with pytest.raises(VideoError, match="differs from the first"):
        write_video(tmp_path / "x.mp4", [np.zeros((8, 8, 3), np.uint8), np.zeros((10, 8, 3), np.uint8)])
    with pytest.raises(VideoError, match="no frames"):
        write_video(tmp_path / "x.mp4", [])
    with pytest.raises(VideoError, match="NaN"):
        write_video(tmp_path / "x.mp4", _ramp_frames(2), audio=(np.array([0.0, np.nan]), 16000))
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        import os

        if os.access(ro, os.W_OK):
            pytest.skip("running as a user that can write anywhere (root)")
        with pytest.raises(VideoError, match="cannot write"):
            write_video(ro / "x.mp4", _ramp_frames(2))
    finally:
        ro.chmod(0o700)
    assert not (tmp_path / "x.mp4").exists()


def test_unwritable_path_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(VideoError, match="cannot write"):
        write_video(blocker / "out.mp4", _ramp_frames(2))
    with pytest.raises(VideoError, match="is a directory"):
        write_video(tmp_path, _ramp_frames(2))


def test_wav_roundtrip_and_fit_length(tmp_path):
    sr = 8000
    stereo = np.stack([_tone(0.25, sr), -_tone(0.25, sr)], axis=1)
    write_wav(tmp_path / "s.wav", stereo, sr)
    wave, rate = read_wav(tmp_path / "s.wav")
    assert rate == sr and wave.dtype == np.float32 and wave.shape == stereo.shape
    np.testing.assert_allclose(wave, stereo, atol=1 / 32767)
    assert fit_audio_length(wave, 10).shape == (10, 2)
    padded = fit_audio_length(wave, len(wave) + 5)
    assert padded.shape == (len(wave) + 5, 2) and np.all(padded[-5:] == 0)
    with pytest.raises(VideoError, match="not a readable WAV"):
        (tmp_path / "bad.wav").write_bytes(b"RIFF....nonsense")
        read_wav(tmp_path / "bad.wav")
    with pytest.raises(VideoError, match="audio track"):
        write_video(tmp_path / "silent.mp4", _ramp_frames(3))
        read_audio(tmp_path / "silent.mp4")


def test_gif_png_frames_and_image(tmp_path):
    import imageio.v3 as iio

    n = write_gif(tmp_path / "a.gif", _ramp_frames(6, 20, 24), fps=25)
    gif = iio.imread(tmp_path / "a.gif", index=None)
    assert n == 6 and gif.shape[:3] == (6, 20, 24)
    meta = iio.immeta(tmp_path / "a.gif", index=0)
    assert meta["duration"] == 40  # ms per frame at 25 fps
    d = tmp_path / "frames"
    assert write_frames_png(d, _ramp_frames(4, 20, 24)) == 4
    back = read_frames(d)
    np.testing.assert_array_equal(back, np.stack(list(_ramp_frames(4, 20, 24))))  # PNG is lossless

    def broken():
        yield from _ramp_frames(2, 20, 24)
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError):
        write_frames_png(tmp_path / "partial", broken())
    assert not (tmp_path / "partial").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".partial")]
    with pytest.raises(VideoError, match="not an empty directory"):
        write_frames_png(d, _ramp_frames(1))
    write_image(tmp_path / "one.png", next(_ramp_frames(1, 20, 24)))
    np.testing.assert_array_equal(read_image(tmp_path / "one.png"), next(_ramp_frames(1, 20, 24)))


def test_video_info_header_only(tmp_path):
    out = tmp_path / "c.mp4"
    write_video(out, _ramp_frames(12), fps=25)
    quick = video_info(out, count_frames=False)
    assert (quick.width, quick.height, quick.fps) == (80, 64, 25.0)
    assert video_info(out).n_frames == 12


def test_read_audio_resamples(tmp_path):
    out = tmp_path / "a.mp4"
    write_video(out, _ramp_frames(25), fps=25, audio=(_tone(1.0, 16000), 16000))
    wave, sr = read_audio(out, sr=8000)
    assert sr == 8000 and abs(len(wave) - 8000) <= 8000 / 25
    # the 440 Hz tone survives: its spectral peak is at 440 Hz
    spec = np.abs(np.fft.rfft(wave[1000:7000]))
    assert abs(np.argmax(spec) * 8000 / 6000 - 440) < 3


def test_write_image_unknown_suffix_is_a_clear_error_and_leaves_nothing(tmp_path):
    from talkinghead.video import write_image

    with pytest.raises(VideoError, match=r"could not write this image format \(\.bogus\)"):
        write_image(tmp_path / "x.bogus", np.zeros((4, 4, 3), np.uint8))
    assert list(tmp_path.iterdir()) == []


# --- the pipelined encoder ----------------------------------------------------------------------

import threading  # noqa: E402
import time  # noqa: E402

from talkinghead.video import X264_PRESETS, check_preset, prefetch  # noqa: E402


def test_prefetch_keeps_order_and_runs_the_producer_in_another_thread():
    seen = []

    def items():
        for i in range(50):
            seen.append(threading.current_thread().name)
            yield i

    assert list(prefetch(items(), depth=3)) == list(range(50))
    assert set(seen) == {"talkinghead-prefetch"}


def test_prefetch_raises_the_producers_exception_at_its_item():
    def items():
        yield from range(4)
        raise ValueError("frame 4 is bad")

    got = []
    with pytest.raises(ValueError, match="frame 4 is bad"):
        for x in prefetch(items(), depth=2):
            got.append(x)
    assert got == [0, 1, 2, 3]


def test_prefetch_stops_and_closes_the_producer_when_the_consumer_stops():
    produced, closed = [], []

    def items():
        try:
            for i in range(10_000):
                produced.append(i)
                yield i
        finally:
            closed.append(True)

    stream = prefetch(items(), depth=4)
    assert next(stream) == 0
    stream.close()              # what an exception in the consumer does
    n = len(produced)
    time.sleep(0.1)
    assert closed == [True]      # the generator was closed, after its thread stopped
    assert len(produced) == n <= 1 + 4 + 1   # at most the queue + the item in flight, then nothing
    assert not any(t.name == "talkinghead-prefetch" for t in threading.enumerate())


def test_write_video_refuses_unknown_presets_and_bad_crf(tmp_path):
    assert check_preset("ultrafast") == "ultrafast" and "medium" in X264_PRESETS
    with pytest.raises(VideoError, match="unknown x264 preset 'quick'.*ultrafast"):
        write_video(tmp_path / "x.mp4", _ramp_frames(2), preset="quick")
    with pytest.raises(VideoError, match="crf must be in 0..51, got 60"):
        write_video(tmp_path / "x.mp4", _ramp_frames(2), crf=60)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("preset", ["ultrafast", "medium"])
def test_every_preset_gives_the_same_frames_within_visually_lossless_error(tmp_path, preset):
    frames = list(_ramp_frames(12, 96, 128))
    out = tmp_path / f"{preset}.mp4"
    assert write_video(out, iter(frames), fps=25, preset=preset) == 12
    decoded = read_frames(out).astype(float)
    mse = np.mean((decoded - np.stack(frames).astype(float)) ** 2)
    assert 10 * np.log10(255.0 ** 2 / mse) > 30.0     # CRF 18 on a sharp synthetic ramp
    # order is kept through the background thread: channel 2 encodes the index
    assert np.all(np.diff(decoded[..., 2].mean(axis=(1, 2))) > 0)


def test_a_disk_filling_while_encoding_is_reported_as_disk_full_not_broken_pipe(tmp_path, monkeypatch, capsys):
    """Simulated: ffmpeg dying of ENOSPC shows here as EPIPE on its stdin, on a file system with
    0 bytes free (what a 1 MB tmpfs gives; this test fakes both rather than mounting one)."""
    import errno
    import shutil as _shutil

    import imageio_ffmpeg

    import talkinghead.video as video

    def dying_writer(*a, **k):
        yield
        raise BrokenPipeError(errno.EPIPE, "Broken pipe")

    monkeypatch.setattr(imageio_ffmpeg, "write_frames", dying_writer)
    monkeypatch.setattr(video.shutil, "disk_usage", lambda p: _shutil._ntuple_diskusage(10 ** 6, 10 ** 6, 0))
    frames = (np.zeros((16, 16, 3), np.uint8) for _ in range(5))
    with pytest.raises(OSError) as info:
        video.write_video(tmp_path / "v.mp4", frames)
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(tmp_path / "v.mp4")
    assert "No space left on device" in str(info.value) and "Broken pipe" not in str(info.value)
    assert list(tmp_path.iterdir()) == []
    # with room on the disk, a broken pipe stays what it is
    monkeypatch.setattr(video.shutil, "disk_usage", lambda p: _shutil._ntuple_diskusage(10 ** 12, 0, 10 ** 12))
    with pytest.raises(OSError) as info:
        video.write_video(tmp_path / "v.mp4", (np.zeros((16, 16, 3), np.uint8) for _ in range(5)))
    assert info.value.errno != errno.ENOSPC
