"""Video input/output shared by the whole package.

Reading uses OpenCV's ``cv2.VideoCapture`` (the decoder the GRID landmark
fixtures were made with, so decoded frames match their landmarks), and yields
RGB ``uint8`` frames ``(H, W, 3)`` — BGR exists only inside this module.
A directory of images (sorted by name) is accepted wherever a video is.
Writing (mp4 with audio, GIF, PNG frames) lives here too (see ``write_video``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import queue
import subprocess
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

import cv2
import numpy as np

from talkinghead.errors import VideoError
from talkinghead.fileio import atomic_path, frame_order, public_mode
from talkinghead.workers import deferred_interrupts

logger = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".ppm", ".pgm", ".tif", ".tiff")


@dataclass(frozen=True)
class VideoInfo:
    """Frame count, rate and size of a video or image directory."""

    n_frames: int
    fps: float
    width: int
    height: int


def _existing(path, what: str = "file") -> Path:
    """``Path(path)``, or :class:`VideoError` "``<path>: no such <what>``" if it does not exist."""
    path = Path(path)
    if not path.exists():
        raise VideoError(f"{path}: no such {what}")
    return path


def _image_files(directory: Path) -> list[Path]:
    files = frame_order(p for p in directory.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)  # frame_2 < frame_10
    if not files:
        raise VideoError(f"{directory}: directory holds no image files ({', '.join(IMAGE_SUFFIXES)})")
    return files


def read_image(path) -> np.ndarray:
    """Read one image file as RGB uint8 ``(H, W, 3)`` (grey images are expanded to 3 channels)."""
    path = Path(path)
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise VideoError(f"{path}: cannot read image (missing file or unsupported format)")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def video_info(path, fps: float = 25.0, count_frames: bool = True) -> VideoInfo:
    """Frame count, fps and size of ``path`` (a video file or a directory of images).

    For an image directory the rate is the ``fps`` argument.  The frame count of a
    video is counted by decoding (container headers are often wrong for MPEG-1);
    ``count_frames=False`` reads the header's count instead (instant, may be wrong).
    """
    path = Path(path)
    if path.is_dir():
        files = _image_files(path)
        h, w = read_image(files[0]).shape[:2]
        return VideoInfo(len(files), float(fps), w, h)
    cap = _open(path)
    try:
        rate = cap.get(cv2.CAP_PROP_FPS) or fps
        w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if count_frames:
            n = 0
            while cap.grab():
                n += 1
        else:
            n = max(int(cap.get(cv2.CAP_PROP_FRAME_COUNT)), 0)
    finally:
        cap.release()
    return VideoInfo(n, float(rate), w, h)


def _open(path: Path) -> "cv2.VideoCapture":
    _existing(path, "video file")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise VideoError(f"{path}: cannot open video (unsupported container or codec)")
    return cap


def iter_frames(path) -> Iterator[np.ndarray]:
    """Yield the frames of a video file or image directory as RGB uint8 ``(H, W, 3)``.

    Streams: only one frame is in memory at a time.
    """
    path = Path(path)
    if path.is_dir():
        for f in _image_files(path):
            yield read_image(f)
        return
    cap = _open(path)
    try:
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            yield cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    finally:
        cap.release()


def read_frames(path, max_frames: int | None = None) -> np.ndarray:
    """All frames (or the first ``max_frames``) of a video as one array ``(T, H, W, 3)`` uint8."""
    frames = []
    for i, f in enumerate(iter_frames(path)):
        if max_frames is not None and i >= max_frames:
            break
        frames.append(f)
    if not frames:
        raise VideoError(f"{path}: video has no decodable frames")
    return np.stack(frames)


# ---------------------------------------------------------------------------
# Audio: WAV files and the audio track of a video
# ---------------------------------------------------------------------------

def _as_float_audio(data: np.ndarray, where: str) -> np.ndarray:
    """PCM samples of any WAV dtype -> float32 in [-1, 1], shape ``(N,)`` or ``(N, C)``."""
    if data.dtype == np.uint8:
        out = (data.astype(np.float32) - 128.0) / 128.0
    elif data.dtype == np.int16:
        out = data.astype(np.float32) / 32768.0
    elif data.dtype == np.int32:
        out = (data.astype(np.float64) / 2147483648.0).astype(np.float32)
    elif data.dtype.kind == "f":
        out = data.astype(np.float32)
    else:
        raise VideoError(f"{where}: unsupported WAV sample type {data.dtype}")
    return out


def read_wav(path) -> tuple[np.ndarray, int]:
    """Read a WAV file as ``(wave, sr)``: float32 samples in [-1, 1], ``(N,)`` mono or ``(N, C)``."""
    from scipy.io import wavfile

    path = _existing(path, "audio file")
    try:
        sr, data = wavfile.read(str(path))
    except (ValueError, OSError) as exc:
        raise VideoError(f"{path}: not a readable WAV file ({exc})") from exc
    return _as_float_audio(data, str(path)), int(sr)


def _check_wave(wave, sr, where: str = "audio") -> tuple[np.ndarray, int]:
    wave = np.asarray(wave)
    if wave.ndim not in (1, 2) or wave.shape[0] == 0:
        raise VideoError(f"{where}: expected samples of shape (N,) or (N, C) with N > 0, got {wave.shape}")
    if wave.dtype.kind not in "fiu":
        raise VideoError(f"{where}: samples must be numeric, got dtype {wave.dtype}")
    wave = _as_float_audio(wave, where) if wave.dtype.kind in "iu" else wave.astype(np.float32)
    if not np.all(np.isfinite(wave)):
        raise VideoError(f"{where}: samples contain NaN or Inf")
    sr = int(sr)
    if sr <= 0:
        raise VideoError(f"{where}: sample rate must be positive, got {sr}")
    return wave, sr


def write_wav(path, wave, sr: int) -> None:
    """Write float samples in [-1, 1] (``(N,)`` or ``(N, C)``) as 16-bit PCM WAV, atomically.

    Values outside [-1, 1] are clipped.  Integer input is taken as PCM of its own type.
    """
    from scipy.io import wavfile

    wave, sr = _check_wave(wave, sr, str(path))
    pcm = np.round(np.clip(wave, -1.0, 1.0) * 32767.0).astype(np.int16)
    path = Path(path)
    _check_writable(path)
    with atomic_path(path, suffix=".wav") as tmp:
        wavfile.write(str(tmp), sr, pcm)


def _ffmpeg_exe() -> str:
    import imageio_ffmpeg

    return imageio_ffmpeg.get_ffmpeg_exe()


def _run_ffmpeg(args: list[str], what: str) -> None:
    """Run ffmpeg to its end; an interrupt kills it (never while it is being started:
    :func:`talkinghead.workers.deferred_interrupts`)."""
    cmd = [_ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-nostdin", "-y", *args]
    with deferred_interrupts():
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _, err = proc.communicate()
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    if proc.returncode != 0:
        raise VideoError(f"{what}: ffmpeg failed ({err.strip()[-500:] or 'no message'})")


def read_audio(path, sr: int | None = None) -> tuple[np.ndarray, int]:
    """The audio of a WAV file or the audio track of a video, as ``(wave float32, sr)``.

    Non-WAV files are decoded by the ffmpeg binary of imageio-ffmpeg; ``sr`` resamples
    (``None`` keeps the file's rate).  Raises :class:`VideoError` if there is no audio.
    """
    path = _existing(path)
    if path.suffix.lower() == ".wav" and sr is None:
        return read_wav(path)
    with tempfile.TemporaryDirectory(prefix="talkinghead-audio-") as tmp:
        out = Path(tmp) / "audio.wav"
        args = ["-i", str(path), "-vn", "-map", "0:a:0", "-acodec", "pcm_s16le"]
        if sr is not None:
            args += ["-ar", str(int(sr))]
        _run_ffmpeg(args + [str(out)], f"{path}: reading the audio track (does it have one?)")
        return read_wav(out)


def fit_audio_length(wave: np.ndarray, n_samples: int) -> np.ndarray:
    """Cut or zero-pad ``wave`` ``(N, ...)`` to exactly ``n_samples`` samples (silence at the end)."""
    if wave.shape[0] >= n_samples:
        return wave[:n_samples]
    pad = np.zeros((n_samples - wave.shape[0],) + wave.shape[1:], wave.dtype)
    return np.concatenate([wave, pad])


def _load_audio_arg(audio) -> tuple[np.ndarray, int]:
    if isinstance(audio, (str, Path)):
        return read_audio(audio)
    try:
        wave, sr = audio
    except (TypeError, ValueError) as exc:
        raise VideoError("audio must be None, a (wave, sample_rate) pair or a path to an audio file") from exc
    return _check_wave(wave, sr)


# ---------------------------------------------------------------------------
# Writing: mp4 (H.264 + AAC), GIF, PNG frames — always atomically
# ---------------------------------------------------------------------------

def _check_frame(frame, index: int, size: tuple[int, int] | None) -> np.ndarray:
    f = np.asarray(frame)
    if f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
        raise VideoError(f"frame {index}: expected RGB uint8 (H, W, 3), got {f.dtype} {f.shape}")
    if size is not None and f.shape[:2] != size:
        raise VideoError(f"frame {index}: size {f.shape[:2]} differs from the first frame's {size}")
    return np.ascontiguousarray(f)


def _checked_frames(frames: Iterable) -> Iterator[np.ndarray]:
    """Yield each frame of ``frames`` checked by :func:`_check_frame` against the first frame's size."""
    size = None
    for i, frame in enumerate(frames):
        f = _check_frame(frame, i, size)
        size = f.shape[:2]
        yield f


def _even(frame: np.ndarray) -> np.ndarray:
    """Replicate the last row / column so both sizes are even (yuv420p needs it)."""
    h, w = frame.shape[:2]
    if h % 2 or w % 2:
        frame = np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
    return frame


#: x264 presets, fastest first (``x264 --help``).  Speed and size at CRF 18 on 720x576 frames
#: are measured by ``talkinghead bench render`` and listed in docs/render.md.
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower",
                "veryslow", "placebo")

#: The preset :func:`write_video` uses unless told otherwise: at CRF 18 every preset is visually
#: lossless (PSNR of the decoded frames within ~1 dB of ``medium``'s, docs/render.md); the
#: fastest one costs a larger file and keeps encoding from being the bottleneck of rendering.
DEFAULT_PRESET = "ultrafast"


def check_preset(preset: str) -> str:
    """``preset`` if it is an x264 preset name, else a :class:`VideoError` listing them."""
    if preset not in X264_PRESETS:
        raise VideoError(f"unknown x264 preset {preset!r} (one of {', '.join(X264_PRESETS)})")
    return preset


def prefetch(items: Iterable, depth: int = 8) -> Iterator:
    """Yield the items of ``items`` while a background thread produces up to ``depth`` ahead.

    The producer (e.g. the render loop: OpenCV warps and NumPy, which release the GIL) and the
    consumer (e.g. writes to ffmpeg's pipe, which release it too) then run at the same time.
    An exception of the producer is raised in the consumer at the item where it happened.  When
    the consumer stops early (an exception, ``close()``), the producer is told to stop, joined
    — it finishes at most the item it is computing — and ``items.close()`` is called if it has one.
    """
    q: queue.Queue = queue.Queue(maxsize=max(1, int(depth)))
    stop = threading.Event()
    done = object()

    def put(entry) -> bool:
        while not stop.is_set():
            try:
                q.put(entry, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def produce() -> None:
        try:
            for item in items:
                if not put((None, item)):
                    return
            put((done, None))
        except BaseException as exc:  # noqa: BLE001  (handed to the consumer, which re-raises it)
            put((exc, None))

    worker = threading.Thread(target=produce, name="talkinghead-prefetch", daemon=True)
    worker.start()
    try:
        while True:
            tag, item = q.get()
            if tag is done:
                return
            if tag is not None:
                raise tag
            yield item
    finally:
        stop.set()
        worker.join()
        close = getattr(items, "close", None)
        if close is not None:
            close()


def _encode_h264(path: Path, frames: Iterable, fps: float, crf: int, preset: str) -> int:
    """Encode ``frames`` to ``path`` (H.264, yuv420p, constant ``fps``); return the frame count.

    The frames are produced in a background thread (:func:`prefetch`) while this thread feeds
    ffmpeg, so the caller's render loop and the encoder overlap.
    """
    import imageio_ffmpeg

    writer = None
    n = 0
    stream = prefetch(_checked_frames(frames))
    try:
        for f in stream:
            if writer is None:
                size = f.shape[:2]
                if size[0] % 2 or size[1] % 2:
                    logger.warning("frame size %s is odd: padding by one pixel for yuv420p", size)
                h, w = _even(f).shape[:2]
                with deferred_interrupts():  # ffmpeg starts in send(None): never leave it unheld
                    writer = imageio_ffmpeg.write_frames(
                        str(path), (w, h), fps=fps, codec="libx264", quality=None, macro_block_size=1,
                        pix_fmt_out="yuv420p", ffmpeg_log_level="error",
                        output_params=["-crf", str(int(crf)), "-preset", preset, "-movflags", "+faststart",
                                       "-an"],
                    )
                    writer.send(None)
            writer.send(_even(f))
            n += 1
    except BaseException as exc:
        stream.close()
        if writer is not None:
            if isinstance(exc, Exception):
                with contextlib.suppress(OSError):  # ffmpeg is gone: its pipe is broken too
                    writer.close()
            else:  # Ctrl-C, SIGTERM: imageio-ffmpeg kills ffmpeg on a KeyboardInterrupt (close would wait)
                with contextlib.suppress(BaseException):
                    writer.throw(KeyboardInterrupt)
        if isinstance(exc, OSError):
            raise _disk_full_error(exc, path) from exc
        raise
    if writer is None:
        raise VideoError(f"{path}: no frames to write")
    try:
        writer.close()
    except OSError as exc:
        raise _disk_full_error(exc, path) from exc
    return n


#: Free bytes below which a failed write is reported as a full disk.
DISK_FULL_BYTES = 1 << 20


def _disk_full_error(exc: OSError, path: Path) -> OSError:
    """``exc`` as the user should see it.  ffmpeg dying of a full disk shows in this process only
    as a broken pipe (``EPIPE`` writing its stdin); so when the file system of ``path`` has less
    than :data:`DISK_FULL_BYTES` free (measured while the partial file is still there), the
    error is ``ENOSPC`` "No space left on device" naming ``path`` instead."""
    import errno

    if exc.errno == errno.ENOSPC:
        return exc
    try:
        free = shutil.disk_usage(path.parent).free
    except OSError:
        return exc
    if free >= DISK_FULL_BYTES:
        return exc
    return OSError(errno.ENOSPC, f"No space left on device (the disk filled while encoding; {free} bytes free)",
                   str(path))


def write_video(path, frames: Iterable, fps: float = 25.0, audio=None, crf: int = 18,
                preset: str = DEFAULT_PRESET, audio_bitrate: str = "128k") -> int:
    """Write RGB uint8 ``(H, W, 3)`` frames as an H.264 ``.mp4`` with optional audio; return the frame count.

    ``frames`` is any iterable (streamed: at most a few frames in memory at a time); it is
    consumed in a background thread while ffmpeg encodes (:func:`prefetch`).  The video has
    exactly one output frame per input frame at constant ``fps``.  ``audio`` is ``None``, a
    ``(wave, sr)`` pair (float in [-1, 1], ``(N,)`` or ``(N, C)``), or a path to a WAV or any
    file with an audio track; it is cut or zero-padded to exactly ``n_frames / fps`` seconds
    before muxing (AAC), so its length matches the video within one frame.  ``crf`` is the
    x264 constant-rate factor (0 lossless ... 51 worst; 18 is visually lossless); ``preset``
    one of :data:`X264_PRESETS` (speed against file size at the same quality).

    The file appears under ``path`` only when complete: an exception (in the frame iterator,
    in ffmpeg) leaves nothing under that name.
    """
    path = Path(path)
    if fps <= 0:
        raise VideoError(f"{path}: fps must be positive, got {fps}")
    if not 0 <= int(crf) <= 51:
        raise VideoError(f"{path}: crf must be in 0..51, got {crf}")
    check_preset(preset)
    wave_sr = _load_audio_arg(audio) if audio is not None else None
    _check_writable(path)
    with atomic_path(path, suffix=".mp4") as tmp:
        if wave_sr is None:
            n = _encode_h264(tmp, frames, fps, crf, preset)
        else:
            with tempfile.TemporaryDirectory(prefix="talkinghead-mux-", dir=path.parent) as work:
                silent = Path(work) / "video.mp4"
                n = _encode_h264(silent, frames, fps, crf, preset)
                wave, sr = wave_sr
                n_samples = int(round(n * sr / fps))
                wav = Path(work) / "audio.wav"
                write_wav(wav, fit_audio_length(wave, n_samples), sr)
                _run_ffmpeg(
                    ["-i", str(silent), "-i", str(wav), "-map", "0:v:0", "-map", "1:a:0", "-c:v", "copy",
                     "-c:a", "aac", "-b:a", audio_bitrate, "-movflags", "+faststart", str(tmp)],
                    f"{path}: muxing audio",
                )
    logger.info("wrote %s: %d frames at %g fps%s", path, n, fps, " with audio" if wave_sr else "")
    return n


def _check_writable(path: Path) -> None:
    """Fail early, naming the path, if ``path`` cannot be created."""
    if path.is_dir():
        raise VideoError(f"{path}: is a directory, expected a file name")
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise VideoError(f"{path}: cannot write here ({parent} is not a writable directory)")


def write_gif(path, frames: Iterable, fps: float = 25.0, loop: int = 0) -> int:
    """Write RGB uint8 frames as an animated GIF (via imageio + Pillow), atomically; return the count.

    GIF delays are whole centiseconds, so 25 fps is exact and other rates are rounded.
    """
    import imageio.v3 as iio

    path = Path(path)
    _check_writable(path)
    checked = list(_checked_frames(frames))
    if not checked:
        raise VideoError(f"{path}: no frames to write")
    duration_ms = 10 * round(100.0 / fps)
    with atomic_path(path, suffix=".gif") as tmp:
        iio.imwrite(tmp, np.stack(checked), extension=".gif", duration=duration_ms, loop=loop)
    return len(checked)


def write_image(path, image) -> None:
    """Write one RGB uint8 ``(H, W, 3)`` image (format from the suffix, e.g. ``.png``) atomically."""
    path = Path(path)
    img = _check_frame(image, 0, None)
    _check_writable(path)
    with atomic_path(path) as tmp:
        try:
            ok = cv2.imwrite(str(tmp), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        except cv2.error:           # OpenCV raises (rather than returning False) for an unknown suffix
            ok = False
        if not ok:
            raise VideoError(f"{path}: cv2 could not write this image format ({path.suffix or 'no suffix'})")


def write_frames_png(directory, frames: Iterable, pattern: str = "frame_{:06d}.png") -> int:
    """Write frames as numbered PNG files in a new ``directory``; return the count.

    The frames go into a temporary directory beside ``directory`` that is renamed into
    place at the end, so an exception leaves no partial directory.  An existing
    ``directory`` must be empty (it is replaced).
    """
    directory = Path(directory)
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        raise VideoError(f"{directory}: exists and is not an empty directory")
    if not directory.exists():  # an empty directory is replaced (its parent is checked by mkdtemp)
        _check_writable(directory)
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="." + directory.name + ".", suffix=".tmp", dir=directory.parent))
    try:
        n = 0
        for i, f in enumerate(_checked_frames(frames)):
            if not cv2.imwrite(str(tmp / pattern.format(i)), cv2.cvtColor(f, cv2.COLOR_RGB2BGR)):
                full = _disk_full_error(OSError(None, "cv2 could not write"), tmp)
                if full.errno is not None:
                    raise OSError(full.errno, full.strerror, str(directory))
                raise VideoError(f"{directory}: cv2 could not write frame {i}")
            n += 1
        if n == 0:
            raise VideoError(f"{directory}: no frames to write")
        public_mode(tmp)
        if directory.exists():
            directory.rmdir()
        os.replace(tmp, directory)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return n


def media_duration(path) -> tuple[int, float]:
    """``(n_frames, seconds)`` of the video stream of ``path``, counted by ffmpeg decoding."""
    import imageio_ffmpeg

    path = _existing(path, "video file")
    try:
        n, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    except (RuntimeError, OSError) as exc:
        raise VideoError(f"{path}: ffmpeg cannot count its frames ({exc})") from exc
    return int(n), float(secs)


# ---------------------------------------------------------------------------
# Output by name: video file, GIF or PNG directory
# ---------------------------------------------------------------------------

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov")


def output_kind(path) -> str:
    """``"video"``, ``"gif"`` or ``"frames"`` from an output name."""
    p = str(path)
    suffix = Path(p).suffix.lower()
    if suffix in VIDEO_SUFFIXES:
        return "video"
    if suffix == ".gif":
        return "gif"
    if suffix == "" or p.endswith(("/", "\\")) or Path(p).is_dir():
        return "frames"
    raise VideoError(f"{path}: unknown output type {suffix!r} (use .mp4, .mkv, .mov, .gif or a directory)")


def write_output(path, frames, fps: float, audio=None, crf: int = 18, preset: str = DEFAULT_PRESET) -> int:
    """Write a frame stream to ``path`` by :func:`output_kind`; returns the frame count
    (``crf`` and ``preset`` apply to video files, see :func:`write_video`)."""
    kind = output_kind(path)
    if kind == "video":
        return write_video(path, frames, fps=fps, audio=audio, crf=crf, preset=preset)
    if audio is not None:
        logger.warning("%s: audio is only muxed into video files; ignored for %s output", path, kind)
    if kind == "gif":
        return write_gif(path, frames, fps=fps)
    return write_frames_png(path, frames)
