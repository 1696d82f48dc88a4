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
Festival once per chunk of prompts, see :func:`festival_batch`; the workers die with
their parent, :mod:`talkinghead.workers`).  Each utterance is staged and moved in by
the worker that made it (:mod:`talkinghead.corpus.staging`), so a killed build resumes
per utterance; the speech options and presets are :mod:`talkinghead.corpus.presets`.
"""

from __future__ import annotations

import logging
import os
import time
from concurrent.futures import as_completed
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from talkinghead.corpus.format import write_manifest
from talkinghead.errors import CorpusError
from talkinghead.fileio import save_npz
from talkinghead.outputs import locks_directory

log = logging.getLogger(__name__)

GENERATOR_VERSION = 1
TRUTH_FORMAT = "talkinghead-synthetic-truth"
PHONE_SET = "arpabet"


def prepare_output_dir(root, overwrite: bool = False) -> Path:
    """Create ``root`` for a one-shot corpus write; refuse a non-empty directory unless
    ``overwrite`` (then remove only what a corpus consists of, finished or not:
    :func:`talkinghead.corpus.staging.open_build`)."""
    from talkinghead.corpus.staging import finish_build, open_build

    root, state = open_build(root, {"one_shot": True}, overwrite=overwrite)
    if state != "new":
        raise CorpusError("output directory is not empty (use --overwrite to replace a corpus there)", root)
    finish_build(root)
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

    speech = options["speech"]
    _WORKER["speaker"] = SyntheticSpeaker(
        fps=options["fps"], head_motion=options["head_motion"], blinks=options["blinks"],
        prosody=speech["prosody"], coarticulation=speech.get("coarticulation", "cohen-massaro"),
        variation=speech.get("variation", True),
    )
    _WORKER["options"] = options
    _WORKER["noise"] = _landmark_noise_model(speech["landmark_noise"])
    _WORKER["tracker"] = None
    if speech["tracker"]:
        from talkinghead.corpus.trackers import get_tracker

        _WORKER["tracker"] = get_tracker(speech["tracker"])


def _landmark_noise_model(kind):
    """None, a fitted :class:`~talkinghead.corpus.tracker_noise.TrackerNoiseModel`, or a pixel sd."""
    from talkinghead.corpus.presets import parse_landmark_noise
    from talkinghead.corpus.tracker_noise import load_model

    k = parse_landmark_noise(kind)
    if k == "none" or k == 0.0:
        return None
    return load_model() if k == "tracker" else float(k)


def festival_batch(texts: Sequence[str], timeout: float = 600.0, stretches: Sequence[float] | None = None) -> list:
    """Synthesise several texts in ONE Festival process: ``[(wave, sr, Alignment), ...]``.

    Same output as calling :func:`talkinghead.labels.festival` per text (the phone
    segments are identical; no word tier), built from its pieces
    (:func:`talkinghead.labels.tts.festival_script` per text, each into its own
    directory, read back with the labels readers), but the voice is loaded once:
    ~0.15 s per prompt instead of ~0.45 s.  ``stretches`` (one per text) slow each
    text down (:func:`talkinghead.labels.tts.festival_script`).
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
    stretches = [1.0] * len(texts) if stretches is None else list(stretches)
    out = []
    with tempfile.TemporaryDirectory(prefix="talkinghead-festival-batch-") as tmp:
        tmp = Path(tmp)
        dirs = []
        parts = []
        for i, (text, stretch) in enumerate(zip(texts, stretches)):
            d = tmp / f"u{i:04d}"
            d.mkdir()
            dirs.append(d)
            parts.append(festival_script(text, d, stretch=stretch))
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


def timing_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of utterance ``index``'s timing (tempo, silences): a stream of its own, so
    the articulation draws (:func:`~talkinghead.corpus.synthetic.utterance_rng`) do not move."""
    return np.random.default_rng([int(seed), int(index), 1])


def prosody_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of utterance ``index``'s prosody (accents, drift)."""
    return np.random.default_rng([int(seed), int(index), 2])


def noise_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of utterance ``index``'s landmark noise."""
    return np.random.default_rng([int(seed), int(index), 3])


def _synth_chunk(items: Sequence[tuple[int, str, str]]) -> list[dict]:
    """Worker: one Festival run for a chunk of prompts, then trajectory, frames and files of each."""
    from talkinghead.corpus.arctic import arctic_alignments
    from talkinghead.corpus.presets import SpeakerOptions
    from talkinghead.corpus.timing import apply_timing, pad_audio

    opts = _WORKER["options"]
    timing = SpeakerOptions(**opts["speech"]).timing
    drawn = [timing.draw(timing_rng(opts["seed"], index)) for index, _, _ in items]
    t0 = time.perf_counter()
    if opts["festival"]:
        spoken = festival_batch([text for _, _, text in items], stretches=[d.stretch for d in drawn])
        spoken = [(pad_audio(w, sr, d.lead_in, d.tail), sr, apply_timing(al, d, stretched=True))
                  for (w, sr, al), d in zip(spoken, drawn)]
    else:
        spoken = [(None, None, apply_timing(arctic_alignments()[uid], d)) for (_, uid, _), d in zip(items, drawn)]
    tts = (time.perf_counter() - t0) / max(len(items), 1)
    entries = []
    for (index, uid, text), (wave, sr, alignment) in zip(items, spoken):
        entry = _synth_one(index, uid, text, alignment, None if wave is None else (wave, sr))
        entry["timing_s"]["tts"] = round(tts, 3)
        entries.append(entry)
    return entries


def _observed_landmarks(index: int, utt, frames: list | None) -> tuple[np.ndarray, str]:
    """The landmarks the corpus stores: exact, plus tracker noise, or a real tracker's on ``frames``."""
    from talkinghead.corpus.tracker_noise import inter_ocular, iid_noise

    opts = _WORKER["options"]
    if _WORKER["tracker"] is not None:
        return _WORKER["tracker"].track(frames, source=f"rendered frames of utterance {index}"), \
            f"tracker {opts['speech']['tracker']}"
    model = _WORKER["noise"]
    if model is None:
        return utt.landmarks, "none (exact)"
    rng = noise_rng(opts["seed"], index)
    if isinstance(model, float):
        return utt.landmarks + iid_noise(utt.n_frames, model, rng), f"iid {model} px"
    iod = inter_ocular(_WORKER["speaker"].face.landmarks)
    return utt.landmarks + model.sample(utt.n_frames, iod, rng), "tracker model (tracker_noise.json)"


def _synth_one(index: int, utt_id: str, text: str, alignment, audio) -> dict:
    """Trajectory, frames and files of one utterance whose timings (and audio) are known,
    staged and then moved into the corpus (:mod:`talkinghead.corpus.staging`)."""
    from talkinghead.corpus.staging import commit_utterance, stage_dir
    from talkinghead.corpus.synthetic import utterance_rng

    opts = _WORKER["options"]
    speaker = _WORKER["speaker"]
    root = Path(opts["root"])
    stage = stage_dir(root, utt_id)
    t1 = time.perf_counter()
    utt = speaker.trajectory(alignment, rng=utterance_rng(opts["seed"], index),
                             prosody_rng=prosody_rng(opts["seed"], index))
    frames = speaker.frames(utt)
    if _WORKER["tracker"] is not None:
        frames = list(frames)  # one utterance: the tracker and the video writer both read them
    landmarks, noise = _observed_landmarks(index, utt, frames)
    entry = write_utterance(stage, utt_id, iter(frames), landmarks, alignment, opts["fps"],
                            transcript=text, audio=audio, video_format=opts["video_format"], crf=opts["crf"])
    oracles = {}
    for name, params in utt.extra["oracle"].items():
        oracles[f"{name}_params"] = params.astype(np.float32)
        oracles[f"{name}_posefree"] = speaker.oracle_landmarks(params)
    save_npz(stage / "truth" / f"{utt_id}.npz",
             {"params": utt.params.astype(np.float32), "posefree": utt.posefree, "head": utt.head,
              "landmarks": utt.landmarks,
              "blinks": utt.blinks.astype(np.float32), "smile": utt.extra["smile"].astype(np.float32),
              "brows": utt.extra["brows"].astype(np.float32), **oracles},
             {"format": TRUTH_FORMAT, "version": 1, "params": list(_params_names()),
              "coarticulation": speaker.coarticulation, "variation": speaker.variation,
              "oracles": {name: ctx for name, ctx in _oracle_contexts().items()},
              "style": {k: float(v) for k, v in vars(utt.style).items()}, "index": index,
              "asymmetry": utt.extra["asymmetry"], "landmark_noise": noise,
              "seed": opts["seed"]})
    entry["truth"] = f"truth/{utt_id}.npz"
    entry["timing_s"] = {"render": round(time.perf_counter() - t1, 3)}
    commit_utterance(root, utt_id, entry)
    return entry


def _oracle_contexts():
    from talkinghead.corpus.synthetic import ORACLES

    return ORACLES


def _params_names():
    from talkinghead.corpus.articulation import PARAMS

    return PARAMS


def _check_festival(use_festival):
    from talkinghead.labels import festival_available

    if use_festival == "auto":
        return festival_available()
    if use_festival and not festival_available():
        from talkinghead.errors import MissingDependencyError
        from talkinghead.labels.tts import INSTALL_HINT

        raise MissingDependencyError("festival", "audio for the synthetic speaker", INSTALL_HINT)
    return bool(use_festival)


def _select_prompts(n_utterances, ids) -> list[tuple[int, tuple[str, str]]]:
    """``[(index, (id, text)), ...]`` of the first ``n_utterances`` prompts or of ``ids``."""
    from talkinghead.corpus.arctic import arctic_prompts

    prompts = list(arctic_prompts())
    if ids is not None:
        wanted = set(ids)
        unknown = wanted - {p[0] for p in prompts}
        if unknown:
            raise CorpusError(f"unknown ARCTIC ids: {sorted(unknown)[:5]}")
        return [(i, p) for i, p in enumerate(prompts) if p[0] in wanted]
    n = len(prompts) if n_utterances is None else int(n_utterances)
    if not 1 <= n <= len(prompts):
        raise ValueError(f"--utterances must be between 1 and {len(prompts)}, got {n}")
    return list(enumerate(prompts[:n]))


@locks_directory("root", "corpus")
def synthesize_corpus(root, n_utterances: int | None = None, seed: int = 0, use_festival="auto",
                      jobs: int | None = None, fps: float = 25.0, video_format: str = "mp4", crf: int = 18,
                      head_motion: bool = True, blinks: bool = True, overwrite: bool = False,
                      ids: Sequence[str] | None = None, progress: bool = True, chunk: int | None = None,
                      speech=None, resume: bool = True) -> dict:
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
        Worker processes (default: the number of CPUs, at most one per utterance).
    chunk : int or None
        Prompts per worker task: one Festival process synthesises a whole chunk
        (:func:`festival_batch`), which loads the voice once.  Default
        ``min(8, ceil(n / (4 · jobs)))`` keeps every worker busy.
    speech : SpeakerOptions or None
        Timing, prosody and landmark noise (:mod:`talkinghead.corpus.presets`; the
        ``paper`` preset is ``speaker_options("paper")``).  Default: none of them.
    resume, overwrite
        The build is resumable per utterance (:mod:`talkinghead.corpus.staging`): with
        ``resume`` an unfinished build with the same settings goes on where it stopped
        (a finished one is returned as it is); ``overwrite`` replaces whatever corpus,
        finished or not, is in ``root`` when its settings differ (or always, without
        ``resume``).
    """
    from talkinghead.corpus.presets import SpeakerOptions
    from talkinghead.corpus.staging import done_entries, finish_build, start_build
    from talkinghead.corpus.synthetic import FACE_IMAGE, SpeakerFace
    from talkinghead.workers import process_pool

    speech = speech if speech is not None else SpeakerOptions()
    items = _select_prompts(n_utterances, ids)
    use_festival = _check_festival(use_festival)
    if speech.tracker:
        from talkinghead.corpus.trackers import get_tracker

        get_tracker(speech.tracker).check_available()  # the install hint before any work
    options = {"generator_version": GENERATOR_VERSION, "seed": int(seed), "festival": bool(use_festival),
               "fps": float(fps), "video_format": video_format, "crf": int(crf), "head_motion": bool(head_motion),
               "blinks": bool(blinks), "speech": speech.to_dict(), "ids": [p[0] for _, p in items]}
    root, state = start_build(root, options, resume=resume, overwrite=overwrite)
    if state == "complete":
        from talkinghead.corpus.format import read_manifest

        log.info("%s already holds this corpus, complete", root)
        return read_manifest(root)
    done = done_entries(root) if state == "resume" else {}
    todo = [(i, p) for i, p in items if p[0] not in done]
    jobs = max(1, min(int(jobs or os.cpu_count() or 1), len(todo) or 1, os.cpu_count() or 1))
    worker_options = dict(options, root=str(root))
    log.info("synthesising %d utterances into %s with %d worker(s), festival=%s (%d already done)", len(todo),
             root, jobs, use_festival, len(done))
    t0 = time.perf_counter()
    entries = list(done.values())
    bar = _progress(len(items), progress)
    bar.update(len(done))
    if chunk is None:
        chunk = min(8, max(1, -(-len(todo) // (4 * jobs))))
    chunks = [[(i, uid, text) for i, (uid, text) in todo[k:k + chunk]] for k in range(0, len(todo), chunk)]
    if jobs == 1:
        _init_worker(worker_options)
        for c in chunks:
            entries.extend(_synth_chunk(c))
            bar.update(len(c))
    elif chunks:
        with process_pool(jobs, _init_worker, (worker_options,)) as pool:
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
        "head_motion": head_motion, "blinks": blinks, "speech": speech.to_dict(), "jobs": jobs,
        "elapsed_s": round(elapsed, 2), "resumed_utterances": len(done),
        "frames_per_s": round((total - sum(e["n_frames"] for e in done.values())) / max(elapsed, 1e-9), 1),
        "build_options": options,
    }
    manifest = write_manifest(root, "synthetic-speaker", fps, face.size, PHONE_SET, entries, seed=seed,
                              source=source)
    finish_build(root)
    log.info("wrote %d utterances, %d frames in %.1f s (%.0f frames/s)", len(entries), total, elapsed,
             total / max(elapsed, 1e-9))
    return manifest


def _progress(total: int, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="utt", desc="synth", disable=not enabled, leave=False)
