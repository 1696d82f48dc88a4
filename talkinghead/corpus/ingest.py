"""Ingest real recordings into a corpus (``talkinghead corpus ingest``).

Input per utterance: a video file (its stem is the utterance id), an alignment
from any forced aligner (HTK ``.lab``, MLF, Festival/ESPS, Praat TextGrid, MBROLA
``.pho``: anything :func:`talkinghead.labels.read_alignment` reads; GRID
``.align`` files use 1/25 ms units: pass ``time_scale=400``) or, instead, a transcript that
:mod:`talkinghead.align` force-aligns to the clip's own audio (pocketsphinx), and landmarks
either as files (``<id>.npy`` ``(T, 68, 2)`` or a directory ``<id>/`` of per-frame
``.pts``) or from a tracker (:mod:`talkinghead.corpus.trackers`).

The frame count always comes from decoding the video; landmarks must have
exactly that many frames and the alignment must end within the corpus
tolerance of it, else :class:`CorpusError` names the files and the numbers.
Videos are copied unchanged (no re-encoding, so frames stay bit-identical to
the landmarks' source) and their audio, when they have any, is extracted to
``audio/<id>.wav``.

A long recording with one alignment per sentence (times absolute in the
recording) is cut into utterances by :func:`cut_recording`: each sentence spans
the frames whose centres lie in its ``[start, end)``, its alignment is
shifted to start at that frame's time, its landmarks sliced, its video
re-encoded (H.264) with the matching piece of audio.
"""

from __future__ import annotations

import logging
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from talkinghead.corpus.build import PHONE_SET, prepare_output_dir, write_utterance
from talkinghead.corpus.format import (
    DEFAULT_TOLERANCE_FRAMES,
    alignment_end_frames,
    check_utterance_id,
    write_manifest,
)
from talkinghead.errors import AlignmentError, CorpusError, LandmarkError, TalkingHeadError, VideoError
from talkinghead.labels.alignment import scale_alignment
from talkinghead.labels.encode import MAX_SECONDS, check_duration
from talkinghead.outputs import check_output, locks_directory

log = logging.getLogger(__name__)

ALIGNMENT_SUFFIXES = (".lab", ".TextGrid", ".textgrid", ".mlf", ".segs", ".xlab", ".pho", ".align", ".txt")
GRID_TIME_SCALE = 400  # GRID .align: 1000 units per 40 ms frame = 400 HTK (100 ns) units each


def find_alignment(directory, utt_id: str) -> Path:
    """The alignment file of ``utt_id`` in ``directory`` (``<id>`` + a known suffix)."""
    d = Path(directory)
    for suf in ALIGNMENT_SUFFIXES:
        p = d / f"{utt_id}{suf}"
        if p.exists():
            return p
    raise CorpusError(f"no alignment for utterance {utt_id!r} (looked for {utt_id}{{{','.join(ALIGNMENT_SUFFIXES)}}})", d)


def find_landmarks(directory, utt_id: str) -> Path:
    """``<id>.npy`` or a directory ``<id>/`` of per-frame ``.pts`` in ``directory``."""
    d = Path(directory)
    for p in (d / f"{utt_id}.npy", d / utt_id):
        if p.exists():
            return p
    raise CorpusError(f"no landmarks for utterance {utt_id!r} (looked for {utt_id}.npy and {utt_id}/)", d)


class AlignmentSource:
    """Where ``ingest`` finds each utterance's alignment: a directory of ``<id>.<suffix>`` files
    (:func:`find_alignment`), or one HTK master label file (``.mlf``, ``#!MLF!#``) holding every
    utterance (its entries matched by pattern or file stem, as :func:`talkinghead.labels.read_alignment`
    does with ``utterance=``).  ``get(uid)`` -> ``(path for messages, Alignment)`` before scaling."""

    def __init__(self, alignments, tier: str | None = None, encoding: str | None = None):
        from talkinghead.labels.readers import read_mlf

        self.path = Path(alignments)
        self.tier, self.encoding = tier, encoding
        self.mlf = None
        if self.path.is_file():
            if self.path.suffix.lower() != ".mlf" and not self.path.read_bytes()[:16].lstrip(b"\xef\xbb\xbf").startswith(b"#!MLF!#"):
                raise CorpusError("--alignments is a file but not an HTK master label file (.mlf); give the "
                                  "directory of <id>.lab / .TextGrid ... files or one .mlf", self.path)
            self.mlf = read_mlf(self.path, encoding=encoding)
        elif not self.path.is_dir():
            raise CorpusError("no such alignment directory or .mlf file (--alignments)", self.path)

    def get(self, uid: str):
        from talkinghead.errors import AlignmentError
        from talkinghead.labels.readers import _pick_mlf, read_alignment

        if self.mlf is None:
            p = find_alignment(self.path, uid)
            return p, read_alignment(p, tier=self.tier, encoding=self.encoding)
        try:
            return self.path, _pick_mlf(self.mlf, uid, self.path)
        except AlignmentError:
            raise CorpusError(f"no alignment for utterance {uid!r} in the MLF file (its entries: "
                              f"{', '.join(list(self.mlf)[:4])}{' ...' if len(self.mlf) > 4 else ''})",
                              self.path) from None


def read_alignment_file(path, time_scale: float = 1.0, word_alignments: bool = False):
    """Read an alignment (any format the labels reader knows), times scaled by ``time_scale``.

    A word-level alignment (GRID ``.align``: symbols that are not phones of the corpus phone set)
    is refused with a :class:`CorpusError` naming the file and the symbols, unless
    ``word_alignments``: then each word's phones are spread over its interval by the phone
    duration model (:func:`talkinghead.labels.words.spread_words`)."""
    from talkinghead.labels import read_alignment

    return checked_alignment(read_alignment(path), path, time_scale, word_alignments)


def checked_alignment(al, path, time_scale: float = 1.0, word_alignments: bool = False):
    """``al`` (read from ``path``) with times scaled by ``time_scale``, its words spread into phones
    when ``word_alignments``, else its symbols checked against the corpus phone set
    (see :func:`read_alignment_file`)."""
    from talkinghead.labels.words import spread_words, unknown_symbols

    al = al if time_scale == 1 else scale_alignment(al, time_scale)
    if word_alignments:
        return spread_words(al, PHONE_SET)
    unknown = unknown_symbols(al, PHONE_SET)
    if unknown:
        grid = f"; GRID .align also needs --time-scale {GRID_TIME_SCALE}" if time_scale == 1 and \
            str(path).endswith(".align") else ""
        raise CorpusError(f"symbols that are not {PHONE_SET} phones: {unknown[:6]}; for a word-level alignment "
                          f"(GRID .align) pass --word-alignments to spread each word's phones over its interval{grid}",
                          path)
    return al


def _extract_audio(video: Path):
    from talkinghead.video import read_audio

    try:
        wave, sr = read_audio(video)
    except (TalkingHeadError, OSError) as exc:
        log.info("%s: no audio track (%s)", video, exc)
        return None
    if wave is None or len(wave) == 0:
        return None
    return wave, sr


TRACKING_FORMAT = "talkinghead-tracking"


def _landmarks_for(video: Path, utt_id: str, landmarks_dir, tracker, pose: str = "3d",
                   max_angle: float | None = None):
    """``(landmarks (T, 68, 2), tracking arrays or None, notes)``: from files, or from the tracker
    (:meth:`~talkinghead.corpus.trackers.MediaPipeTracker.track_clip`: lost frames interpolated or
    refused) with, for ``pose="3d"``, the 3D head pose of every frame (:mod:`talkinghead.aam.pose3d`)."""
    from talkinghead.aam.landmarks import read_landmark_sequence

    if landmarks_dir is not None:
        return read_landmark_sequence(find_landmarks(landmarks_dir, utt_id), n_points=68), None, []
    if tracker is None:
        raise CorpusError("give landmarks (--landmarks DIR) or a tracker (--tracker NAME)", video)
    from talkinghead.corpus.trackers import get_tracker
    from talkinghead.video import iter_frames

    trk = get_tracker(tracker) if isinstance(tracker, str) else tracker
    if not hasattr(trk, "track_clip"):  # a plain tracker object: landmarks only
        return trk.track(iter_frames(video), source=str(video)), None, []
    try:
        track = trk.track_clip(iter_frames(video), source=str(video))
    except LandmarkError as exc:
        raise CorpusError(exc.reason, exc.path) from None
    arrays = {**track.arrays(), "landmarks": track.landmarks}
    notes = []
    if track.interpolated:
        notes.append(f"face lost in {len(track.interpolated)} frames, interpolated: {list(track.interpolated)[:20]}")
    if pose == "3d":
        arrays.update(head_poses(track, max_angle, notes))
    return track.landmarks, arrays, notes


def head_poses(track, max_angle: float | None, notes: list) -> dict:
    """The 3D pose arrays of a :class:`~talkinghead.corpus.trackers.Track`: the utterance's canonical
    face, per-frame pose and the frontal shapes; a note naming the frames turned past ``max_angle``."""
    from talkinghead.aam import pose3d
    from talkinghead.corpus.trackers import MEDIAPIPE_TO_IBUG68

    pts3 = track.mesh[:, list(MEDIAPIPE_TO_IBUG68), :]
    canon = pose3d.canonical_face(pts3)
    poses = pose3d.fit_poses(pts3, canon)
    limit = pose3d.DEFAULT_MAX_ANGLE if max_angle is None else max_angle
    turned = poses.turned(limit)
    if len(turned):
        notes.append(f"head turned past {limit:g} degrees in {len(turned)} frames: {turned[:20].tolist()}"
                     + (" ..." if len(turned) > 20 else ""))
        log.warning("head turned past %g degrees in frames %s", limit, turned.tolist())
    return {**poses.arrays(), "points3d": pts3, "canonical": canon, "frontal": pose3d.frontalize(pts3, poses),
            "turned": turned.astype(np.int64)}


@dataclass
class IngestReport:
    """What :func:`ingest` did: the manifest written and per-utterance notes."""

    manifest: dict
    notes: list

    def summary(self, root) -> "CorpusSummary":
        """:func:`corpus_summary` of the corpus written at ``root``."""
        return corpus_summary(root, self.manifest)


#: Minutes of speech below which ``corpus ingest`` warns that the data is too little to train on:
#: on the built-in speaker's learning curve (docs/real-data.md) the network's test error falls
#: steeply up to 4 min of *training* speech, the 80 % training split of 5 min.
MIN_SPEECH_MINUTES = 5.0


@dataclass
class CorpusSummary:
    """How much a corpus holds: ``speech_minutes`` (non-silence phones), ``total_minutes``,
    ``phones_covered`` / ``phones_missing`` of the phone set, ``interpolated_frames`` (face lost,
    filled in), ``turned`` (``{id: number of frames turned past the angle}``)."""

    speech_minutes: float
    total_minutes: float
    phones_covered: tuple
    phones_missing: tuple
    n_phones: int
    interpolated_frames: int
    turned: dict

    def lines(self) -> list[str]:
        """The summary ``corpus ingest`` prints, then its warnings (lines starting ``warning:``)."""
        out = [f"speech: {self.speech_minutes:.2f} min (of {self.total_minutes:.2f} min of video); phones covered: "
               f"{len(self.phones_covered)} of {self.n_phones}"
               + (f" (missing: {' '.join(self.phones_missing)})" if self.phones_missing else ""),
               f"frames where the face was lost and interpolated: {self.interpolated_frames}; utterances with the "
               f"head turned past the angle: {len(self.turned)}"
               + (f" ({', '.join(f'{k}: {v} frames' for k, v in list(self.turned.items())[:5])})" if self.turned else "")]
        if self.speech_minutes < MIN_SPEECH_MINUTES:
            out.append(f"warning: {self.speech_minutes:.2f} min of speech is too little to train on: on the built-in "
                       "speaker the network's test error falls steeply up to 4 min of training speech (the 80 % "
                       f"training split of {MIN_SPEECH_MINUTES:g} min) and little after (docs/real-data.md, "
                       "learning curve); record more")
        if self.phones_missing:
            out.append(f"warning: {len(self.phones_missing)} phones of the phone set never occur; the network "
                       "cannot learn their mouth shapes (record sentences that contain them, e.g. ARCTIC prompts)")
        return out


def corpus_summary(root, manifest: dict) -> CorpusSummary:
    """Count speech, phone coverage, interpolated and turned frames over a corpus's utterances."""
    from talkinghead.labels import UNITS_PER_SECOND, get_phone_set, read_alignment

    ps = get_phone_set(manifest.get("phone_set", PHONE_SET))
    speech = 0
    seen = set()
    for u in manifest["utterances"]:
        al = read_alignment(Path(root) / u["alignment"])
        alphabet = al.alphabet or ps.detect_alphabet([s.phone for s in al.segments])
        for seg in al.segments:
            phone = ps.lookup(seg.phone, alphabet)
            if phone is not None and phone != ps.silence:
                speech += seg.duration
                seen.add(phone)
    phones = [p for p in ps.phones if p != ps.silence]
    frames = sum(u["n_frames"] for u in manifest["utterances"])
    return CorpusSummary(
        speech_minutes=speech / UNITS_PER_SECOND / 60, total_minutes=frames / float(manifest["fps"]) / 60,
        phones_covered=tuple(p for p in phones if p in seen), phones_missing=tuple(p for p in phones if p not in seen),
        n_phones=len(phones), interpolated_frames=sum(int(u.get("interpolated_frames", 0))
                                                      for u in manifest["utterances"]),
        turned={u["id"]: len(u["turned_frames"]) for u in manifest["utterances"] if u.get("turned_frames")})


@locks_directory("out", "corpus")
def ingest(videos: Sequence, out, alignments_dir=None, landmarks_dir=None, tracker=None, time_scale: float = 1.0,
           fps: float | None = None, name: str = "recording", seed: int = 0,
           tolerance_frames: int = DEFAULT_TOLERANCE_FRAMES, overwrite: bool = False,
           progress: bool = False, resume: bool = True, word_alignments: bool = False,
           transcripts=None, audio_dir=None, aligner: str = "pocketsphinx",
           max_mismatch: float | None = "default", pose: str = "3d", max_angle: float | None = None,
           tier: str | None = None, encoding: str | None = None, max_seconds: float | None = None) -> IngestReport:
    """Build a corpus at ``out`` from ``videos`` (one utterance each) with their alignments and landmarks.

    Alignments must be phone-level, unless ``word_alignments`` (GRID ``.align``): see
    :func:`read_alignment_file`.  Without ``alignments_dir``, each clip is force-aligned to its
    transcript (:mod:`talkinghead.align`, ``aligner="pocketsphinx"``): ``transcripts`` is the text of
    the one clip (a ``str``), a ``{id: text}`` mapping or a directory of ``<id>.txt`` (a ``Path``); the audio is the clip's
    own, or ``audio_dir/<id>.*``; ``max_mismatch`` refuses a transcript that does not fit the audio
    (``"default"``: :data:`talkinghead.align.DEFAULT_MAX_MISMATCH`; ``None`` accepts any).  Every clip is
    aligned before anything is written, so a bad transcript leaves no output directory.

    With a tracker, ``tracking/<id>.npz`` keeps the mesh, the frames found and the detector score of
    every frame; ``pose="3d"`` adds the 3D head pose (:mod:`talkinghead.aam.pose3d`) and the frontal
    shapes, and notes the frames turned past ``max_angle`` degrees (default
    :data:`talkinghead.aam.pose3d.DEFAULT_MAX_ANGLE`); ``pose="2d"`` stores no pose (the AAM then
    normalises by a 2D similarity, as with landmark files).  A first clip that fails leaves nothing.
    ``tier``: the TextGrid tier of the phones (default: one named phones, phone, ...); ``encoding``:
    the alignments' text encoding (default: UTF-8 / UTF-16).
    ``max_seconds``: the cap on one utterance (default one hour, :func:`talkinghead.labels.encode.check_duration`).

    Returns an :class:`IngestReport`.  Raises :class:`CorpusError` (naming the
    files) when counts disagree or pieces are missing; nothing is left under
    ``out/corpus.json`` then.  ``progress`` shows a tqdm bar over the videos.

    Resumable per utterance (:mod:`talkinghead.corpus.staging`): after a failure
    or a kill, the same call goes on with the videos not yet ingested (fix the
    failing one first); ``overwrite`` replaces a corpus made with other settings
    (with ``resume=False``, always).
    """
    from tqdm.auto import tqdm

    from talkinghead.corpus.format import read_manifest
    from talkinghead.corpus.staging import done_entries, finish_build, remove_corpus, start_build

    videos = [Path(v) for v in videos]
    if not videos:
        raise CorpusError("no video files given")
    ids = [check_utterance_id(v.stem, v) for v in videos]
    if len(set(ids)) != len(ids):
        raise CorpusError(f"two videos share an utterance id (file stem): {sorted(i for i in ids if ids.count(i) > 1)[:3]}")
    for v in videos:  # before the output directory is made
        if not v.is_file():
            raise CorpusError("no such video file", v)
    if (alignments_dir is None) == (transcripts is None):
        raise CorpusError("give the alignments (--alignments DIR) or the transcripts to align (--transcript TEXT, "
                          "--transcripts DIR), one of the two")
    check_output(out, {"VIDEO": videos, "--alignments": alignments_dir, "--landmarks": landmarks_dir,
                       "--transcripts": transcripts if isinstance(transcripts, Path) else None,
                       "--audio": audio_dir}, replaces=True)
    forced = {} if transcripts is None else align_videos(videos, ids, transcripts, audio_dir, aligner, max_mismatch,
                                                          progress)
    options = {"kind": "ingest", "videos": [str(v.resolve()) for v in videos],
               "alignments": str(Path(alignments_dir).resolve()) if alignments_dir is not None else None,
               "aligner": aligner if transcripts is not None else None,
               "transcripts": {u: _transcript(f.alignment) for u, f in forced.items()},
               "landmarks": str(Path(landmarks_dir).resolve()) if landmarks_dir is not None else None,
               "tracker": tracker if isinstance(tracker, str) or tracker is None else type(tracker).__name__,
               "time_scale": float(time_scale), "fps": fps, "name": name, "seed": int(seed),
               "tolerance_frames": int(tolerance_frames), "pose": pose}  # not word_alignments: a refused word-level run resumes
    if tier is not None:  # only when given, so that builds made before these options still resume
        options["tier"] = tier
    if encoding is not None:
        options["encoding"] = encoding
    source = AlignmentSource(alignments_dir, tier, encoding) if alignments_dir is not None else None  # before
    # the corpus is made
    root, state = start_build(out, options, resume=resume, overwrite=overwrite)
    if state == "complete":
        m = read_manifest(root)
        return IngestReport(m, [f"{root} already holds this corpus ({len(m['utterances'])} utterances)"])
    done = done_entries(root) if state == "resume" else {}
    entries, notes = [], []
    committed = [0]
    try:
        manifest = _ingest_all(root, videos, ids, done, forced, source, entries, notes, committed, fps,
                               landmarks_dir, tracker, time_scale, word_alignments, tolerance_frames, pose,
                               max_angle, name, seed, alignments_dir, options, progress,
                               MAX_SECONDS if max_seconds is None else max_seconds)
    except BaseException:
        if state == "new" and committed[0] == 0:
            remove_corpus(root)  # the first clip failed: leave nothing behind
        raise
    finish_build(root)
    return IngestReport(manifest, notes)


def _ingest_all(root, videos, ids, done, forced, source, entries, notes, committed, fps, landmarks_dir, tracker,
                time_scale, word_alignments, tolerance_frames, pose, max_angle, name, seed, alignments_dir, options,
                progress, max_seconds) -> dict:
    """The per-utterance loop of :func:`ingest`; returns the manifest written."""
    from tqdm.auto import tqdm

    from talkinghead.corpus.staging import commit_utterance, stage_dir
    from talkinghead.video import video_info

    size = None
    rate = fps
    for video, uid in tqdm(list(zip(videos, ids)), desc="ingest", unit="utt", disable=not progress, leave=False):
        try:
            info = video_info(video)
        except VideoError as exc:
            raise CorpusError(str(exc)) from exc  # the VideoError already names the file
        r = float(fps or info.fps)
        if rate is None:
            rate = r
        if abs(r - rate) > 1e-6:
            raise CorpusError(f"frame rate {r} differs from the corpus rate {rate}", video)
        if size is None:
            size = (info.width, info.height)
        elif (info.width, info.height) != size:
            raise CorpusError(f"frame size {info.width}x{info.height} differs from the corpus size {size}", video)
        if uid in done:
            entries.append(done[uid])
            notes.append(f"{uid}: ingested by an earlier run")
            continue
        if uid in forced:
            al_path, alignment = video, forced[uid].alignment
        else:
            al_path, alignment = source.get(uid)
            alignment = checked_alignment(alignment, al_path, time_scale, word_alignments)
        # the one-hour cap of one utterance (labels.encode.check_duration), before any per-frame array
        check_duration(alignment, info.n_frames, rate, max_seconds)
        lm, tracking, track_notes = _landmarks_for(video, uid, landmarks_dir, tracker, pose, max_angle)
        if lm.shape[0] != info.n_frames:
            raise CorpusError(f"utterance {uid}: the video has {info.n_frames} frames but the landmarks have "
                              f"{lm.shape[0]}", video)
        end = alignment_end_frames(alignment, rate)
        if abs(end - info.n_frames) > tolerance_frames:
            raise CorpusError(f"utterance {uid}: the alignment ends at frame {end:.1f} but the video has "
                              f"{info.n_frames} frames (tolerance {tolerance_frames}; wrong time unit? "
                              f"GRID .align needs --time-scale {GRID_TIME_SCALE})", al_path)
        staged = stage_dir(root, uid)
        entry = _copy_utterance(staged, uid, video, lm, alignment, info.n_frames)
        if uid in forced:
            entry["alignment_mismatch"] = round(forced[uid].mismatch, 3)
        if tracking is not None:
            entry.update(_write_tracking(staged, uid, tracking, pose))
        commit_utterance(root, uid, entry)
        committed[0] += 1
        entries.append(entry)
        aligned = f", aligned: {forced[uid].summary()}" if uid in forced else ""
        notes.append(f"{uid}: {info.n_frames} frames, alignment ends at frame {end:.1f}, "
                     f"audio {'yes' if entries[-1]['audio'] else 'no'}{aligned}"
                     + "".join(f"; {n}" for n in track_notes))
    manifest = write_manifest(root, name, rate, size, PHONE_SET, entries, seed=seed,
                              tolerance_frames=tolerance_frames,
                              source={"kind": "ingested", "videos": [str(v) for v in videos],
                                      "alignments": str(alignments_dir) if alignments_dir else None,
                                      "aligner": options["aligner"], "time_scale": time_scale,
                                      "landmarks": str(landmarks_dir) if landmarks_dir else None,
                                      "tracker": tracker if isinstance(tracker, str) else None,
                                      "pose": pose if tracker is not None else None,
                                      "build_options": options})
    return manifest


def _transcript_of(transcripts, uid: str, video: Path, n_videos: int):
    """The words of utterance ``uid``: ``transcripts`` is one text (one video), ``{id: text}`` or a
    directory of ``<id>.txt``."""
    from talkinghead.align import read_transcript, transcript_words

    if isinstance(transcripts, Path):
        path = transcripts / f"{uid}.txt"
        if not path.is_file():
            raise CorpusError(f"no transcript for utterance {uid!r} (looked for {uid}.txt)", transcripts)
        return read_transcript(path)
    if isinstance(transcripts, str):
        if n_videos != 1:
            raise CorpusError(f"one transcript text for {n_videos} videos: give --transcripts DIR of <id>.txt")
        return transcript_words(transcripts, video)
    if uid not in transcripts:
        raise CorpusError(f"no transcript for utterance {uid!r}", video)
    return transcript_words(transcripts[uid], video)


def _audio_of(audio_dir, uid: str, video: Path) -> Path:
    """``audio_dir/<id>.<any suffix>`` (the first in name order), or the clip itself."""
    if audio_dir is None:
        return video
    hits = sorted(p for p in Path(audio_dir).glob(f"{uid}.*") if p.is_file())
    if not hits:
        raise CorpusError(f"no audio for utterance {uid!r} (looked for {uid}.*)", audio_dir)
    return hits[0]


def align_videos(videos: Sequence[Path], ids: Sequence[str], transcripts, audio_dir=None,
                 aligner: str = "pocketsphinx", max_mismatch="default", progress: bool = False) -> dict:
    """Force-align every clip to its transcript (:mod:`talkinghead.align`): ``{id: ForcedAlignment}``.

    The first clip that cannot be aligned (no audio, empty transcript, words without a
    pronunciation, a transcript that does not fit) is a :class:`CorpusError` naming it."""
    from tqdm.auto import tqdm

    from talkinghead.align import ALIGNERS, DEFAULT_MAX_MISMATCH, PocketsphinxAligner, speech_samples

    if aligner not in ALIGNERS:
        raise CorpusError(f"unknown aligner {aligner!r}; available: {', '.join(ALIGNERS)}")
    if isinstance(transcripts, (str, Path)) and not isinstance(transcripts, str):
        transcripts = Path(transcripts)
    if isinstance(transcripts, Path) and not transcripts.is_dir():
        raise CorpusError("the transcripts directory does not exist", transcripts)
    engine = PocketsphinxAligner(max_mismatch=DEFAULT_MAX_MISMATCH if max_mismatch == "default" else max_mismatch)
    out = {}
    for video, uid in tqdm(list(zip(videos, ids)), desc="align", unit="utt", disable=not progress, leave=False):
        try:
            words = _transcript_of(transcripts, uid, video, len(videos))
            out[uid] = engine.align(speech_samples(_audio_of(audio_dir, uid, video)), words, source=video)
        except AlignmentError as exc:
            raise CorpusError(exc.reason, exc.path) from None
        log.info("%s: aligned, %s", uid, out[uid].summary())
    return out


def _write_tracking(root: Path, uid: str, arrays: dict, pose: str) -> dict:
    """Write ``tracking/<id>.npz`` (per-frame tracker output and pose) under the staging ``root``;
    the manifest entry's fields for it."""
    from talkinghead.fileio import save_npz

    rel = f"tracking/{uid}.npz"
    save_npz(root / rel, arrays, {"format": TRACKING_FORMAT, "version": 1, "pose": pose}, compress=True)
    found = np.asarray(arrays["found"])
    out = {"tracking": rel, "pose": pose, "interpolated_frames": int((~found).sum())}
    if "turned" in arrays:
        out["turned_frames"] = [int(t) for t in arrays["turned"]]
    return out


def _copy_utterance(root: Path, uid: str, video: Path, lm: np.ndarray, alignment, n_frames: int) -> dict:
    from talkinghead.aam.landmarks import write_landmark_sequence
    from talkinghead.fileio import atomic_path
    from talkinghead.labels import write_lab
    from talkinghead.video import write_wav

    video_rel = f"video/{uid}{video.suffix.lower()}"
    with atomic_path(root / video_rel) as tmp:
        shutil.copyfile(video, tmp)
    lm_rel = f"landmarks/{uid}.npy"
    write_landmark_sequence(root / lm_rel, lm)
    al_rel = f"alignments/{uid}.lab"
    write_lab(alignment, root / al_rel)
    audio = _extract_audio(video)
    audio_rel = None
    if audio is not None:
        audio_rel = f"audio/{uid}.wav"
        write_wav(root / audio_rel, audio[0], audio[1])
    return {"id": uid, "video": video_rel, "landmarks": lm_rel, "alignment": al_rel, "audio": audio_rel,
            "transcript": _transcript(alignment), "n_frames": int(n_frames)}


def _clip_start(alignment):
    """Drop segments that a cut left empty (all before time 0)."""
    from talkinghead.labels import Alignment

    segs = tuple(s for s in alignment.segments if s.end > s.start)
    words = None if alignment.words is None else tuple(w for w in alignment.words if w.end > w.start)
    return Alignment(segs, words=words, path=alignment.path, alphabet=alignment.alphabet)


def _take(frames_iter, f0: int, f1: int):
    """Frames ``f0 <= k < f1`` of an ``enumerate`` iterator positioned at or before ``f0``."""
    out = []
    if f1 <= f0:
        return out
    for k, fr in frames_iter:
        if k >= f0:
            out.append((k, fr))
        if k >= f1 - 1:
            break
    return out


def _transcript(alignment) -> str:
    if alignment.words:
        words = [w.phone for w in alignment.words if w.phone.lower() not in ("sil", "sp", "pau", "")]
        return " ".join(words)
    return ""


@locks_directory("out", "corpus")
def cut_recording(video, sentences: Sequence[tuple[str, object]], out, landmarks: np.ndarray,
                  fps: float | None = None, name: str = "recording", seed: int = 0,
                  tolerance_frames: int = DEFAULT_TOLERANCE_FRAMES, overwrite: bool = False) -> dict:
    """Cut one long recording into utterances, one per ``(id, alignment)`` in ``sentences``.

    Each alignment has times absolute in the recording; the utterance covers the
    frames whose centres lie in ``[start, end)`` (so adjacent sentences share no
    frame), and its alignment is shifted by the first frame's start time (a start
    up to half a frame earlier is clipped to 0).
    ``landmarks (T, 68, 2)`` belong to the whole recording.  Returns the manifest.
    """
    from talkinghead.labels import UNITS_PER_SECOND
    from talkinghead.video import iter_frames, video_info

    video = Path(video)
    info = video_info(video)
    rate = float(fps or info.fps)
    landmarks = np.asarray(landmarks, dtype=np.float64)
    if len(landmarks) != info.n_frames:
        raise CorpusError(f"the video has {info.n_frames} frames but the landmarks have {len(landmarks)}", video)
    spans = []
    for uid, al in sentences:
        check_utterance_id(uid, video)
        # the frames whose centres (k + 1/2) / fps fall inside [start, end): adjacent sentences
        # never share a frame
        f0 = int(math.ceil(al.start / UNITS_PER_SECOND * rate - 0.5 - 1e-9))
        f1 = int(math.ceil(al.end / UNITS_PER_SECOND * rate - 0.5 - 1e-9))
        if f1 > info.n_frames + tolerance_frames or f1 <= f0:
            raise CorpusError(f"sentence {uid}: frames {f0}..{f1} fall outside the {info.n_frames}-frame video",
                              al.path or video)
        spans.append((uid, al, f0, min(f1, info.n_frames)))
    check_output(out, {"VIDEO": video}, replaces=True)
    audio = _extract_audio(video)
    root = prepare_output_dir(out, overwrite)
    # stream the video once, handing each sentence its frames (sentences must not overlap)
    entries = []
    spans.sort(key=lambda sp: sp[2])
    for (u_prev, _, _, e_prev), (u_next, _, s_next, _) in zip(spans, spans[1:]):
        if s_next < e_prev:
            raise CorpusError(f"sentences {u_prev} and {u_next} overlap (frames {s_next} < {e_prev})", video)
    frames_iter = iter(enumerate(iter_frames(video)))
    for uid, al, f0, f1 in spans:
        frames = [fr for k, fr in _take(frames_iter, f0, f1)]
        offset = int(round(f0 / rate * UNITS_PER_SECOND))
        shifted = _clip_start(scale_alignment(al, 1.0, offset, clip=True))
        piece = None
        if audio is not None:
            wave, sr = audio
            a0, a1 = int(round(f0 / rate * sr)), int(round(f1 / rate * sr))
            piece = (wave[a0:a1], sr)
        entries.append(write_utterance(root, uid, iter(frames), landmarks[f0:f1], shifted, rate,
                                       transcript=_transcript(shifted), audio=piece))
    return write_manifest(root, name, rate, (info.width, info.height), PHONE_SET, entries, seed=seed,
                          tolerance_frames=tolerance_frames,
                          source={"kind": "cut", "video": str(video), "sentences": len(entries)})
