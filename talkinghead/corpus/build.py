"""Write corpora: the per-utterance files and the synthetic-speaker corpus generator.

:func:`write_utterance` puts one utterance's files in place (each written
atomically by its owner's writer: ``talkinghead.video.write_video`` /
``write_frames_png`` / ``write_wav``, ``talkinghead.labels.write_lab``,
``talkinghead.aam.landmarks.write_landmark_sequence``) and returns its manifest
entry; the manifest (:func:`talkinghead.corpus.format.write_manifest`) is
written last, so a corpus directory without ``corpus.json`` is an unfinished one.

:func:`synthesize_corpus` is ``talkinghead corpus synth``: the ARCTIC part-A
prompts spoken by the built-in :class:`~talkinghead.corpus.synthetic.SyntheticSpeaker`,
in parallel worker processes (rendering and Festival both run inside the workers;
Festival once per chunk of prompts, see :func:`festival_batch`).
"""

from __future__ import annotations

import logging
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from talkinghead.corpus.format import MANIFEST_NAME, write_manifest
from talkinghead.errors import CorpusError
from talkinghead.fileio import save_npz

log = logging.getLogger(__name__)

GENERATOR_VERSION = 1
TRUTH_FORMAT = "talkinghead-synthetic-truth"
PHONE_SET = "arpabet"


def prepare_output_dir(root, overwrite: bool = False) -> Path:
    """Create ``root``; refuse a non-empty directory unless ``overwrite`` (then remove
    only the files a corpus consists of: manifest, video/, frames/, landmarks/, ...)."""
    import shutil

    root = Path(root)
    if root.exists() and not root.is_dir():
        raise CorpusError("output path exists and is not a directory", root)
    if root.exists() and any(root.iterdir()):
        if not overwrite:
            raise CorpusError("output directory is not empty (use --overwrite to replace a corpus there)", root)
        if not (root / MANIFEST_NAME).exists():
            raise CorpusError("refusing to overwrite a non-empty directory that holds no corpus.json", root)
        for sub in ("video", "frames", "landmarks", "alignments", "audio", "truth", "cache"):
            shutil.rmtree(root / sub, ignore_errors=True)
        (root / MANIFEST_NAME).unlink()
    root.mkdir(parents=True, exist_ok=True)
    return root


def write_utterance(root, utt_id: str, frames: Iterable[np.ndarray], landmarks: np.ndarray, alignment,
                    fps: float, transcript: str = "", audio: tuple[np.ndarray, int] | None = None,
                    video_format: str = "mp4", crf: int = 18, preset: str = "veryfast") -> dict:
    """Write one utterance under ``root`` and return its manifest entry (paths relative to ``root``).

    ``frames`` is streamed (an iterator is fine); the frame count written must equal
    ``len(landmarks)``, else :class:`CorpusError`.  ``video_format`` is ``"mp4"``
    (H.264, with ``audio`` muxed in when given) or ``"frames"`` (a PNG directory).
    """
    from talkinghead.aam.landmarks import write_landmark_sequence
    from talkinghead.labels import write_lab
    from talkinghead.video import write_frames_png, write_video, write_wav

    root = Path(root)
    landmarks = np.asarray(landmarks, dtype=np.float64)
    if video_format == "mp4":
        video_rel = f"video/{utt_id}.mp4"
        n = write_video(root / video_rel, frames, fps=fps, audio=audio, crf=crf, preset=preset)
    elif video_format == "frames":
        video_rel = f"frames/{utt_id}"
        n = write_frames_png(root / video_rel, frames)
    else:
        raise ValueError(f"video_format must be 'mp4' or 'frames', got {video_format!r}")
    if n != len(landmarks):
        raise CorpusError(f"utterance {utt_id}: wrote {n} frames but have {len(landmarks)} landmark frames",
                          root / video_rel)
    lm_rel = f"landmarks/{utt_id}.npy"
    write_landmark_sequence(root / lm_rel, landmarks)
    al_rel = f"alignments/{utt_id}.lab"
    write_lab(alignment, root / al_rel)
    audio_rel = None
    if audio is not None:
        audio_rel = f"audio/{utt_id}.wav"
        write_wav(root / audio_rel, audio[0], audio[1])
    return {"id": utt_id, "video": video_rel, "landmarks": lm_rel, "alignment": al_rel, "audio": audio_rel,
            "transcript": transcript, "n_frames": int(n)}


# ----------------------------------------------------------------------------- synthetic corpus

_WORKER: dict = {}


def _init_worker(options: dict) -> None:
    from talkinghead.corpus.synthetic import SyntheticSpeaker

    _WORKER["speaker"] = SyntheticSpeaker(
        fps=options["fps"], head_motion=options["head_motion"], blinks=options["blinks"],
    )
    _WORKER["options"] = options


def festival_batch(texts: Sequence[str], timeout: float = 600.0) -> list:
    """Synthesise several texts in ONE Festival process: ``[(wave, sr, Alignment), ...]``.

    Same output as calling :func:`talkinghead.labels.festival` per text (the phone
    segments are identical; no word tier), built from its pieces
    (:func:`talkinghead.labels.tts.festival_script` per text, each into its own
    directory, read back with the labels readers), but the voice is loaded once:
    ~0.15 s per prompt instead of ~0.45 s.
    """
    import subprocess
    import tempfile

    from talkinghead.errors import MissingDependencyError, TTSError
    from talkinghead.labels import Alignment
    from talkinghead.labels.readers import decode_text, parse_xlabel
    from talkinghead.labels.tts import INSTALL_HINT, festival_executable, festival_script, read_wav

    exe = festival_executable()
    if exe is None:
        raise MissingDependencyError("festival", "audio for the synthetic speaker", INSTALL_HINT)
    out = []
    with tempfile.TemporaryDirectory(prefix="talkinghead-festival-batch-") as tmp:
        tmp = Path(tmp)
        dirs = []
        parts = []
        for i, text in enumerate(texts):
            d = tmp / f"u{i:04d}"
            d.mkdir()
            dirs.append(d)
            parts.append(festival_script(text, d))
        script = tmp / "batch.scm"
        script.write_text("\n".join(parts), encoding="utf-8")
        try:
            proc = subprocess.run([exe, "-b", str(script)], capture_output=True, text=True, timeout=timeout, cwd=tmp)
        except subprocess.TimeoutExpired:
            raise TTSError(f"festival did not finish {len(texts)} prompts within {timeout} s") from None
        for text, d in zip(texts, dirs):
            if not (d / "out.wav").exists() or not (d / "out.segs").exists():
                err = (proc.stderr + proc.stdout).strip()
                raise TTSError(f"festival failed on {text[:40]!r} (exit {proc.returncode}): {err[-400:]}")
            wave, sr = read_wav(d / "out.wav")
            segs = parse_xlabel(decode_text((d / "out.segs").read_bytes(), d / "out.segs"), None)
            out.append((wave, sr, Alignment(segs.segments)))
    return out


def _synth_chunk(items: Sequence[tuple[int, str, str]]) -> list[dict]:
    """Worker: one Festival run for a chunk of prompts, then trajectory, frames and files of each."""
    from talkinghead.corpus.arctic import arctic_alignments

    opts = _WORKER["options"]
    t0 = time.perf_counter()
    if opts["festival"]:
        spoken = festival_batch([text for _, _, text in items])
    else:
        spoken = [(None, None, arctic_alignments()[uid]) for _, uid, _ in items]
    tts = (time.perf_counter() - t0) / max(len(items), 1)
    entries = []
    for (index, uid, text), (wave, sr, alignment) in zip(items, spoken):
        entry = _synth_one(index, uid, text, alignment, None if wave is None else (wave, sr))
        entry["timing_s"]["tts"] = round(tts, 3)
        entries.append(entry)
    return entries


def _synth_one(index: int, utt_id: str, text: str, alignment, audio) -> dict:
    """Trajectory, frames and files of one utterance whose timings (and audio) are known."""
    from talkinghead.corpus.synthetic import utterance_rng

    opts = _WORKER["options"]
    speaker = _WORKER["speaker"]
    root = Path(opts["root"])
    t1 = time.perf_counter()
    utt = speaker.trajectory(alignment, rng=utterance_rng(opts["seed"], index))
    entry = write_utterance(root, utt_id, speaker.frames(utt), utt.landmarks, alignment, opts["fps"],
                            transcript=text, audio=audio, video_format=opts["video_format"], crf=opts["crf"])
    save_npz(root / "truth" / f"{utt_id}.npz",
             {"params": utt.params.astype(np.float32), "posefree": utt.posefree, "head": utt.head,
              "blinks": utt.blinks.astype(np.float32), "smile": utt.extra["smile"].astype(np.float32)},
             {"format": TRUTH_FORMAT, "version": 1, "params": list(_params_names()),
              "style": {k: float(v) for k, v in vars(utt.style).items()}, "index": index,
              "asymmetry": utt.extra["asymmetry"],
              "seed": opts["seed"]})
    entry["truth"] = f"truth/{utt_id}.npz"
    entry["timing_s"] = {"render": round(time.perf_counter() - t1, 3)}
    return entry


def _params_names():
    from talkinghead.corpus.articulation import PARAMS

    return PARAMS


def synthesize_corpus(root, n_utterances: int | None = None, seed: int = 0, use_festival="auto",
                      jobs: int | None = None, fps: float = 25.0, video_format: str = "mp4", crf: int = 18,
                      head_motion: bool = True, blinks: bool = True, overwrite: bool = False,
                      ids: Sequence[str] | None = None, progress: bool = True, chunk: int | None = None) -> dict:
    """Generate the built-in speaker's corpus at ``root``; returns the manifest.

    Parameters
    ----------
    n_utterances : int or None
        The first ``n`` ARCTIC part-A prompts (all 593 if None).
    seed : int
        Seeds every utterance (``rng([seed, index])``) and the stored split.
    use_festival : "auto", True or False
        Festival slt voice for audio + timings; without it (or with False) the shipped
        slt alignments give identical timings and there is no audio.
    jobs : int or None
        Worker processes (default: the number of CPUs).
    chunk : int or None
        Prompts per worker task: one Festival process synthesises a whole chunk
        (:func:`festival_batch`), which loads the voice once.  Default
        ``min(8, ceil(n / (4 · jobs)))`` keeps every worker busy.
    """
    from talkinghead.corpus.arctic import arctic_prompts
    from talkinghead.corpus.synthetic import FACE_IMAGE, SpeakerFace

    prompts = list(arctic_prompts())
    if ids is not None:
        wanted = set(ids)
        unknown = wanted - {p[0] for p in prompts}
        if unknown:
            raise CorpusError(f"unknown ARCTIC ids: {sorted(unknown)[:5]}")
        items = [(i, p) for i, p in enumerate(prompts) if p[0] in wanted]
    else:
        n = len(prompts) if n_utterances is None else int(n_utterances)
        if not 1 <= n <= len(prompts):
            raise ValueError(f"--utterances must be between 1 and {len(prompts)}, got {n}")
        items = list(enumerate(prompts[:n]))
    if use_festival == "auto":
        from talkinghead.labels import festival_available

        use_festival = festival_available()
    elif use_festival:
        from talkinghead.labels import festival_available

        if not festival_available():
            from talkinghead.errors import MissingDependencyError
            from talkinghead.labels.tts import INSTALL_HINT

            raise MissingDependencyError("festival", "audio for the synthetic speaker", INSTALL_HINT)
    root = prepare_output_dir(root, overwrite)
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    options = {"root": str(root), "seed": int(seed), "festival": bool(use_festival), "fps": float(fps),
               "video_format": video_format, "crf": int(crf), "head_motion": head_motion, "blinks": blinks}
    log.info("synthesising %d utterances into %s with %d worker(s), festival=%s", len(items), root, jobs,
             use_festival)
    t0 = time.perf_counter()
    entries = []
    bar = _progress(len(items), progress)
    if chunk is None:
        chunk = min(8, max(1, -(-len(items) // (4 * jobs))))
    chunks = [[(i, uid, text) for i, (uid, text) in items[k:k + chunk]] for k in range(0, len(items), chunk)]
    if jobs == 1:
        _init_worker(options)
        for c in chunks:
            entries.extend(_synth_chunk(c))
            bar.update(len(c))
    else:
        with ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker, initargs=(options,)) as pool:
            futures = {pool.submit(_synth_chunk, c): len(c) for c in chunks}
            for fut in as_completed(futures):
                entries.extend(fut.result())
                bar.update(futures[fut])
    bar.close()
    elapsed = time.perf_counter() - t0
    face = SpeakerFace.builtin()
    total = sum(e["n_frames"] for e in entries)
    source = {
        "kind": "synthetic", "generator": "talkinghead.corpus.synthetic", "generator_version": GENERATOR_VERSION,
        "seed": int(seed), "festival": bool(use_festival), "timings": "festival slt" if use_festival else
        "shipped festival slt alignments (no audio)", "face": str(FACE_IMAGE.relative_to(FACE_IMAGE.parents[2])),
        "head_motion": head_motion, "blinks": blinks, "jobs": jobs, "elapsed_s": round(elapsed, 2),
        "frames_per_s": round(total / max(elapsed, 1e-9), 1),
    }
    manifest = write_manifest(root, "synthetic-speaker", fps, face.size, PHONE_SET, entries, seed=seed,
                              source=source)
    log.info("wrote %d utterances, %d frames in %.1f s (%.0f frames/s)", len(entries), total, elapsed,
             total / max(elapsed, 1e-9))
    return manifest


def _progress(total: int, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="utt", desc="synth", disable=not enabled, leave=False)
