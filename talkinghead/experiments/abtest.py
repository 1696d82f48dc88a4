"""The A/B preference test of Section 5.4 (Fig. 4 of Fan et al., ICASSP 2015): a listening-test kit
and its scoring.

The paper showed listeners pairs of videos of the same test sentence, one made by the BLSTM and
one by the HMM system, and asked which looked more natural: 61.5 % preferred the BLSTM, 15.5 %
had no preference and 23.0 % preferred the HMM.  This module makes such a test for any two
training runs and scores the answers.

``talkinghead abtest make RUN_A RUN_B --corpus CORPUS --n 10 -o DIR`` (:func:`make_kit`) draws N
utterances of the corpus's test split, predicts V with both systems, renders each into the
utterance's own recording with its original audio (no caption: the videos are blind) and writes::

    DIR/index.html     the test page: offline, self-contained apart from the videos; one pair at a
                       time, both videos must have played to their end before an answer (left /
                       neutral / right); the answers are saved as a CSV ``listener,trial,choice``
    DIR/videos/        trial-01-left.mp4, trial-01-right.mp4, ... (H.264 + AAC)
    DIR/key.json       {"systems": {"A": name, "B": name}, "kit": id,
                        "trials": [{"trial": 1, "utterance": id, "left": "A" | "B"}, ...]}
    DIR/kit.json       how the kit was made: runs, corpus, split, seed

Each kit has a random id (``key["kit"]``); the page writes it in a fourth column ``kit`` of every
answer, and scoring refuses a sheet of another kit.  Sheets are read as a spreadsheet may save
them: UTF-8 with or without a byte-order mark, UTF-16 (LE/BE, with a BOM or detected from its
zero bytes), else Windows-1252 / Latin-1 (:func:`decode_sheet`).  ``make --overwrite`` deletes
only what a kit consists of; an earlier kit holding anything else (response sheets, ``score.json``,
a user's notes) is moved aside whole to ``DIR.replaced-<kit id or time>/`` and the command says so.

The page never reads ``key.json``: it knows only which video goes on which side.  Which system
is on the left is drawn at random and balanced across trials (:func:`balanced_sides`).

``talkinghead abtest score DIR responses.csv...`` (:func:`score_kit`) maps each answer through the
key to A, B or neutral and reports the Fig. 4 percentages, a two-sided exact binomial test of A
against B with the ties left out (:func:`preference_test`: ``scipy.stats.binomtest``, Clopper–Pearson
95 % interval of P(A preferred | a preference)), and for each listener the counts and the rate of
choosing the left side (a position bias check); it writes ``DIR/score.json``.
"""

from __future__ import annotations

import csv
import json
import logging
import os
import shutil
import tempfile
import time
import uuid
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Sequence

import numpy as np

from talkinghead._cliutil import examples, int_range
from talkinghead.errors import CorpusError, FileFormatError
from talkinghead.fileio import atomic_write, public_mode, write_json
from talkinghead.outputs import check_output, directory_lock

log = logging.getLogger(__name__)

__all__ = [
    "CHOICES",
    "Response",
    "balanced_sides",
    "decode_sheet",
    "make_key",
    "make_kit",
    "preference_test",
    "read_key",
    "read_responses",
    "register",
    "score_kit",
    "tally",
]

KEY_FILE = "key.json"
PAGE_FILE = "index.html"
KIT_FILE = "kit.json"
SCORE_FILE = "score.json"
VIDEO_DIR = "videos"
#: The header of a response sheet and the answers a listener can give (the page adds a column
#: ``kit``, the kit's id; sheets without it are scored with a warning).
CSV_HEADER = ("listener", "trial", "choice")
KIT_COLUMN = "kit"
#: What a kit directory consists of (all that ``make --overwrite`` deletes).
KIT_ENTRIES = (PAGE_FILE, VIDEO_DIR, KEY_FILE, KIT_FILE)
CHOICES = ("left", "neutral", "right")
SYSTEMS = ("A", "B")
#: Fig. 4 of the paper: BLSTM against HMM, percent of the answers.
PAPER_FIG4 = {"BLSTM": 61.5, "neutral": 15.5, "HMM": 23.0}


# ----------------------------------------------------------------------------- the key

def balanced_sides(n: int, rng: np.random.Generator) -> list[str]:
    """Which system is on the left in each of ``n`` trials: ``"A"`` or ``"B"``, each exactly
    ``n // 2`` times (the odd one out drawn at random), in a random order: a random permutation of
    a balanced list, so that each system is as often on either side and no pattern gives it away."""
    sides = ["A"] * (n // 2) + ["B"] * (n // 2)
    if n % 2:
        sides.append(SYSTEMS[int(rng.integers(2))])
    return [sides[i] for i in rng.permutation(n)]


def other(system: str) -> str:
    """The other system: ``"A"`` -> ``"B"``, ``"B"`` -> ``"A"``."""
    return "B" if system == "A" else "A"


def make_key(names: Sequence[str], utterance_ids: Sequence[str], n: int, seed: int = 0) -> dict:
    """The key of an A/B test: ``n`` utterances drawn without replacement from ``utterance_ids``
    (in a random order: the order of the trials) and a balanced left/right assignment, all from
    ``np.random.default_rng(seed)``.  ``names``: the systems A and B.

    Returns ``{"systems": {"A": name, "B": name}, "trials": [{"trial": i, "utterance": id,
    "left": "A" | "B"}, ...]}`` with trials numbered from 1."""
    if len(utterance_ids) < n:
        raise ValueError(f"{n} trials need {n} utterances, but only {len(utterance_ids)} are given")
    rng = np.random.default_rng(seed)
    chosen = [utterance_ids[i] for i in rng.choice(len(utterance_ids), size=n, replace=False)]
    sides = balanced_sides(n, rng)
    return {"systems": dict(zip(SYSTEMS, names)),
            "trials": [{"trial": i + 1, "utterance": u, "left": s} for i, (u, s) in enumerate(zip(chosen, sides))]}


def read_key(kit_dir) -> dict:
    """``DIR/key.json``, checked: systems A and B, trials numbered uniquely, ``left`` A or B.
    A missing or malformed key is a :class:`FileFormatError` naming it."""
    path = Path(kit_dir) / KEY_FILE
    if not path.is_file():
        raise FileFormatError("no key.json here: not a kit made by 'talkinghead abtest make'", path)
    try:
        key = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FileFormatError(f"not valid JSON ({exc})", path) from exc
    systems = key.get("systems") if isinstance(key, dict) else None
    if not isinstance(systems, dict) or sorted(systems) != list(SYSTEMS) or \
            not all(isinstance(v, str) for v in systems.values()):
        raise FileFormatError('expected "systems": {"A": name, "B": name}', path)
    if "kit" in key and not (isinstance(key["kit"], str) and key["kit"]):
        raise FileFormatError(f'expected "kit": the kit id (a string), got {key["kit"]!r}', path)
    trials = key.get("trials")
    if not isinstance(trials, list) or not trials:
        raise FileFormatError('expected a non-empty list "trials"', path)
    seen = set()
    for i, t in enumerate(trials):
        ok = (isinstance(t, dict) and isinstance(t.get("trial"), int) and not isinstance(t.get("trial"), bool)
              and isinstance(t.get("utterance"), str) and t.get("left") in SYSTEMS)
        if not ok:
            raise FileFormatError(f'trials[{i}]: expected {{"trial": int, "utterance": id, "left": "A" or "B"}}, '
                                  f"got {t!r}", path)
        if t["trial"] in seen:
            raise FileFormatError(f"trials[{i}]: trial {t['trial']} appears twice", path)
        seen.add(t["trial"])
    return key


# ----------------------------------------------------------------------------- making the kit

def _system_names(run_dirs: Sequence[Path], models) -> list[str]:
    """Display names of the two systems: the run's own name (e.g. ``FBB-128``), with the run
    directory's name added when both runs have the same one."""
    names = []
    for run, model in zip(run_dirs, models):
        pipe = (getattr(model, "meta", None) or {}).get("pipeline") or {}
        names.append(str(pipe.get("name") or Path(run).name))
    if names[0] == names[1]:
        names = [f"{n} ({Path(r).resolve().name})" for n, r in zip(names, run_dirs)]
    if names[0] == names[1]:
        names = [f"{n} [{s}]" for n, s in zip(names, SYSTEMS)]
    return names


def _prepare_output(out_dir: Path, overwrite: bool) -> None:
    """Refuse an existing non-empty ``out_dir``, unless ``overwrite`` and it is an earlier kit
    (what it holds beyond :data:`KIT_ENTRIES` is kept: :func:`_replace_kit`)."""
    if out_dir.exists() and not out_dir.is_dir():
        raise FileFormatError("exists and is not a directory (expected the kit's output directory)", out_dir)
    if out_dir.is_dir() and any(out_dir.iterdir()):
        if not (out_dir / KEY_FILE).exists():
            raise FileFormatError("exists, is not empty and holds no A/B kit (no key.json): refusing to replace "
                                  "it; choose another directory", out_dir)
        if not overwrite:
            raise FileFormatError("already holds an A/B kit: pass --overwrite to replace it (its key.json "
                                  "and any answers scored against it will no longer match)", out_dir)


def trial_video(trial: int, side: str) -> str:
    """The page-relative path of a trial's video on ``side`` (it names no system)."""
    return f"{VIDEO_DIR}/trial-{trial:02d}-{side}.mp4"


def write_page(path, key: dict) -> None:
    """The test page (``talkinghead/data/abtest/page.html``) with the trials' video paths filled in:
    ``[{"trial": i, "left": video, "right": video}, ...]`` -- and nothing of the key."""
    trials = [{"trial": t["trial"], "left": trial_video(t["trial"], "left"), "right": trial_video(t["trial"], "right")}
              for t in key["trials"]]
    template = resources.files("talkinghead").joinpath("data/abtest/page.html").read_text(encoding="utf-8")
    # JSON inside <script>: "</" would end the element, so it is escaped (the JSON stays the same)
    page = template.replace("__TRIALS_JSON__", json.dumps(trials).replace("</", "<\\/"))
    page = page.replace("__KIT_JSON__", json.dumps(str(key.get("kit", ""))).replace("</", "<\\/"))
    with atomic_write(path, "w") as fh:
        fh.write(page)


def make_kit(run_a, run_b, corpus, out_dir, n: int = 10, seed: int = 0, split: str = "test",
             blend: str = "feather", crf: int = 18, overwrite: bool = False, progress: bool = False) -> dict:
    """Make the A/B test kit of Section 5.4 in ``out_dir`` (see the module docstring) and return its key.

    ``run_a`` / ``run_b``: run directories (:func:`talkinghead.system.load_run`); ``corpus``: the
    corpus whose ``split`` utterances are drawn (``n`` of them, with ``seed``; :func:`make_key`).
    Each trial's two videos are each system's V̂ ``(T, n_a)`` rendered into the utterance's own
    recording with its audio (:func:`talkinghead.system.render_comparison`, one panel, no
    caption).  The kit is built in a temporary directory beside ``out_dir`` and renamed into place
    when complete, so an interruption leaves no half kit.
    """
    out_dir = Path(out_dir)
    runs = [Path(run_a), Path(run_b)]
    check_output(out_dir, {"RUN_A": runs[0], "RUN_B": runs[1], "--corpus": corpus}, replaces=True)
    with directory_lock(out_dir, "A/B kit", beside=True):
        _prepare_output(out_dir, overwrite)
        return _make_kit(runs, corpus, out_dir, n, seed, split, blend, crf, progress)


def _replace_kit(out_dir: Path) -> None:
    """Make room for the new kit at ``out_dir``: an empty directory is removed, an earlier kit
    holding only :data:`KIT_ENTRIES` deleted, and an earlier kit holding anything else (response
    sheets, ``score.json``, notes) moved aside whole to ``DIR.replaced-<kit id>`` (its answers
    belong with its key), with a warning naming the place."""
    if not out_dir.exists():
        return
    present = sorted(p.name for p in out_dir.iterdir())
    if not present:
        out_dir.rmdir()
        return
    foreign = [n for n in present if n not in KIT_ENTRIES]
    if not foreign:
        shutil.rmtree(out_dir)
        return
    try:
        old_id = read_key(out_dir).get("kit") or time.strftime("%Y%m%d-%H%M%S")
    except FileFormatError:
        old_id = time.strftime("%Y%m%d-%H%M%S")
    aside = out_dir.with_name(f"{out_dir.name}.replaced-{old_id}")
    k = 1
    while aside.exists():
        k += 1
        aside = out_dir.with_name(f"{out_dir.name}.replaced-{old_id}-{k}")
    os.replace(out_dir, aside)
    log.warning("%s held files no kit writes (%s): the earlier kit with them was moved to %s", out_dir,
                ", ".join(foreign[:5]) + (" ..." if len(foreign) > 5 else ""), aside)


def _make_kit(runs, corpus, out_dir: Path, n, seed, split, blend, crf, progress) -> dict:
    from tqdm import tqdm

    import talkinghead.hmm.model  # noqa: F401  (registers the reader of hmm.npz runs with load_run)
    from talkinghead.corpus.features import encode_labels
    from talkinghead.system import label_settings_from_meta, load_run, open_corpus, predict, render_comparison

    loaded = [load_run(r) for r in runs]
    names = _system_names(runs, [m for m, _ in loaded])
    c = open_corpus(corpus)
    pool = [u.id for u in c.split(split)]
    if len(pool) < n:
        raise CorpusError(f"the {split} split has {len(pool)} utterance(s), fewer than the {n} trials asked for "
                          f"(--n)", c.root)
    key = make_key(names, pool, n, seed)
    key["kit"] = uuid.uuid4().hex[:12]  # ties the response sheets to this kit (not to its seed: two kits differ)

    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="." + out_dir.name + ".", suffix=".tmp", dir=out_dir.parent))
    try:
        (tmp / VIDEO_DIR).mkdir()
        bar = tqdm(total=2 * n, desc="abtest videos", unit="video", disable=not progress, leave=False)
        for t in key["trials"]:
            u = c[t["utterance"]]
            order = {"left": t["left"], "right": other(t["left"])}
            for side, system in order.items():
                model, aam = loaded[SYSTEMS.index(system)]
                L = encode_labels(u, c.fps, label_settings_from_meta(getattr(model, "meta", None), c.phone_set))
                V = predict(model, [L])[0]
                render_comparison(aam, u, {system: V}, tmp / trial_video(t["trial"], side), fps=c.fps,
                                  blend=blend, crf=crf, recorded=False, captions=False)
                bar.update()
        bar.close()
        write_json(tmp / KEY_FILE, key)
        write_json(tmp / KIT_FILE, {"format": "talkinghead.abtest", "version": 1,
                                    "runs": {s: str(r.resolve()) for s, r in zip(SYSTEMS, runs)},
                                    "corpus": str(Path(c.root).resolve()), "split": split, "n": n, "seed": seed,
                                    "audio": all(c[t["utterance"]].audio is not None for t in key["trials"])})
        write_page(tmp / PAGE_FILE, key)
        public_mode(tmp)
        _replace_kit(out_dir)
        os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    log.info("wrote the A/B kit %s: %d trials, A = %s, B = %s", out_dir, n, *names)
    return key


# ----------------------------------------------------------------------------- scoring

@dataclass(frozen=True)
class Response:
    """One answer of a response sheet, and where it was read (file, 1-based line)."""

    listener: str
    trial: int
    choice: str
    path: str
    line: int


def decode_sheet(data: bytes) -> tuple[str, str]:
    """The text of a response sheet as a spreadsheet may have saved it, and the encoding used:
    a byte-order mark decides (UTF-8, UTF-16 LE/BE); without one, zero bytes at every other
    position mean UTF-16 (LE when the zeros are the odd bytes); then strict UTF-8; else
    Windows-1252 (Excel's "CSV" on Western Windows), and Latin-1 for the five bytes cp1252 leaves
    undefined.  Never fails: Latin-1 decodes every byte string."""
    import codecs

    if data.startswith(codecs.BOM_UTF8):
        return data[len(codecs.BOM_UTF8):].decode("utf-8", errors="replace"), "utf-8-sig"
    for bom, enc in ((codecs.BOM_UTF16_LE, "utf-16-le"), (codecs.BOM_UTF16_BE, "utf-16-be")):
        if data.startswith(bom):
            return data[len(bom):].decode(enc, errors="replace"), "utf-16"
    head = data[:200]
    if len(head) >= 4 and head.count(0) >= len(head) // 3:
        enc = "utf-16-le" if head[1::2].count(0) > head[0::2].count(0) else "utf-16-be"
        return data.decode(enc, errors="replace"), enc
    try:
        return data.decode("utf-8"), "utf-8"
    except UnicodeDecodeError:
        pass
    try:
        return data.decode("cp1252"), "cp1252"
    except UnicodeDecodeError:
        return data.decode("latin-1"), "latin-1"


def read_responses(path, trials, kit: str | None = None) -> list[Response]:
    """The answers of one response sheet (CSV with the header ``listener,trial,choice`` and, from
    the page, a fourth column ``kit``; choice ``left`` / ``right`` / ``neutral``).  ``trials``: the
    trial numbers of the key; ``kit``: the kit's id (``key["kit"]``), which every row's ``kit``
    must equal.  The encoding is detected (:func:`decode_sheet`).  A wrong header, an unknown
    trial, a bad choice, an empty listener or another kit's id is a :class:`FileFormatError`
    naming the file and line."""
    import io

    path = Path(path)
    trials = set(trials)
    text, _encoding = decode_sheet(path.read_bytes())
    rows = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(rows, None)
    except csv.Error as exc:
        raise FileFormatError(f"not a readable CSV ({exc})", path, 1) from exc
    if header is None:
        raise FileFormatError(f"empty file: expected the header {','.join(CSV_HEADER)}", path, 1)
    names = tuple(h.strip().lower() for h in header)
    if names not in (CSV_HEADER, CSV_HEADER + (KIT_COLUMN,)):
        raise FileFormatError(f"expected the header {','.join(CSV_HEADER)}[,{KIT_COLUMN}], got {','.join(header)!r}",
                              path, 1)
    has_kit = len(names) == len(CSV_HEADER) + 1
    if kit and not has_kit:
        log.warning("%s: the sheet has no kit column, so nothing shows it answers this kit (%s)", path, kit)
    out = []
    try:
        for row in rows:
            line = rows.line_num
            if not any(cell.strip() for cell in row):
                continue
            if has_kit:
                if len(row) != len(names):
                    raise FileFormatError(f"expected {len(names)} fields ({','.join(names)}), got {len(row)}",
                                          path, line)
                sheet_kit = row[-1].strip()
                if kit and sheet_kit != kit:
                    raise FileFormatError(f"this answer belongs to kit {sheet_kit!r}, not to this kit {kit!r}: a "
                                          "sheet of another test", path, line)
                row = row[:-1]
            out.append(_response(row, trials, path, line))
    except csv.Error as exc:
        raise FileFormatError(f"not a readable CSV ({exc})", path, rows.line_num) from exc
    return out


def _response(row: list[str], trials: set, path: Path, line: int) -> Response:
    if len(row) != len(CSV_HEADER):
        raise FileFormatError(f"expected {len(CSV_HEADER)} fields (listener,trial,choice), got {len(row)}", path, line)
    listener, trial, choice = (cell.strip() for cell in row)
    if not listener:
        raise FileFormatError("empty listener", path, line)
    try:
        number = int(trial)
    except ValueError:
        raise FileFormatError(f"trial {trial!r} is not a number", path, line) from None
    if number not in trials:
        raise FileFormatError(f"unknown trial {number} (the key has trials {min(trials)}..{max(trials)})", path, line)
    if choice.lower() not in CHOICES:
        raise FileFormatError(f"bad choice {choice!r}: expected left, neutral or right", path, line)
    return Response(listener, number, choice.lower(), str(path), line)


def preference_test(n_a: int, n_b: int) -> tuple[float | None, list[float] | None]:
    """Two-sided exact binomial test of "A and B are preferred equally often" on the answers that
    prefer one (ties left out): ``n_a`` successes in ``n_a + n_b`` trials at p = 0.5
    (``scipy.stats.binomtest``), and the Clopper–Pearson 95 % interval of P(A | a preference)
    (``proportion_ci(method="exact")``).  ``(None, None)`` when nobody preferred either."""
    from scipy.stats import binomtest

    if n_a + n_b == 0:
        return None, None
    res = binomtest(n_a, n_a + n_b, p=0.5, alternative="two-sided")
    ci = res.proportion_ci(confidence_level=0.95, method="exact")
    return float(res.pvalue), [float(ci.low), float(ci.high)]


def _percent(count: int, total: int) -> float:
    return 100.0 * count / total if total else 0.0


def tally(key: dict, responses: Sequence[Response]) -> dict:
    """Map answers through the key (left/right -> the system on that side) and count them.

    Returns the :func:`score_kit` dictionary: ``A``, ``neutral``, ``B`` (percent of all answers,
    as in Fig. 4), ``n``, ``p_value`` and ``ci95`` (:func:`preference_test`), ``counts``,
    ``n_decisive``, ``left_rate`` (left / (left + right)) and ``listeners`` (per listener: the
    counts, left and right, the left rate and the trials not answered).  Two answers of one
    listener to one trial are a :class:`FileFormatError` naming both places."""
    left_of = {t["trial"]: t["left"] for t in key["trials"]}
    seen: dict[tuple[str, int], Response] = {}
    counts = {"A": 0, "neutral": 0, "B": 0}
    sides = {"left": 0, "right": 0}
    listeners: dict[str, dict] = {}
    for r in responses:
        if (r.listener, r.trial) in seen:
            first = seen[(r.listener, r.trial)]
            raise FileFormatError(f"listener {r.listener!r} answers trial {r.trial} a second time (first at "
                                  f"{first.path}:{first.line})", r.path, r.line)
        seen[(r.listener, r.trial)] = r
        if r.choice == "neutral":
            system = "neutral"
        else:
            system = left_of[r.trial] if r.choice == "left" else other(left_of[r.trial])
        row = listeners.setdefault(r.listener, {"A": 0, "neutral": 0, "B": 0, "left": 0, "right": 0, "n": 0})
        row[system] += 1
        row["n"] += 1
        counts[system] += 1
        if r.choice in sides:
            row[r.choice] += 1
            sides[r.choice] += 1
    n = sum(counts.values())
    for name, row in listeners.items():
        decisive = row["left"] + row["right"]
        row["left_rate"] = row["left"] / decisive if decisive else None
        row["missing_trials"] = sorted(set(left_of) - {t for (who, t) in seen if who == name})
    p_value, ci95 = preference_test(counts["A"], counts["B"])
    decisive = sides["left"] + sides["right"]
    return {"systems": dict(key["systems"]), "A": _percent(counts["A"], n), "neutral": _percent(counts["neutral"], n),
            "B": _percent(counts["B"], n), "n": n, "p_value": p_value, "ci95": ci95, "counts": counts,
            "n_decisive": counts["A"] + counts["B"], "left_rate": sides["left"] / decisive if decisive else None,
            "listeners": dict(sorted(listeners.items()))}


def score_kit(kit_dir, response_files: Sequence) -> dict:
    """Score the response sheets of a kit (:func:`read_key`, :func:`read_responses`, :func:`tally`)
    and write ``DIR/score.json``; returns what it wrote (plus ``files``: the sheets read).  It holds
    the kit's lock (the one ``abtest make`` takes), so a second scorer, or a kit being remade, is
    refused in one line instead of racing on ``score.json``."""
    kit_dir = Path(kit_dir)
    with directory_lock(kit_dir, "A/B kit", beside=True):
        return _score_locked(kit_dir, response_files)


def _score_locked(kit_dir: Path, response_files: Sequence) -> dict:
    """:func:`score_kit` once the kit's lock is held."""
    key = read_key(kit_dir)
    numbers = [t["trial"] for t in key["trials"]]
    responses = [r for f in response_files for r in read_responses(f, numbers, key.get("kit"))]
    if not responses:
        raise FileFormatError("the response sheets hold no answers", ", ".join(str(f) for f in response_files))
    result = tally(key, responses)
    result["files"] = [str(f) for f in response_files]
    for name, row in result["listeners"].items():
        if row["missing_trials"]:
            log.warning("listener %r did not answer trial(s) %s", name, row["missing_trials"])
    write_json(kit_dir / SCORE_FILE, result)
    return result


# ----------------------------------------------------------------------------- command line

def register(subparsers) -> None:
    """``talkinghead abtest make | score``."""
    from talkinghead.render.composite import BLENDS

    p = subparsers.add_parser("abtest", help="make, score: A/B preference test of two systems (Section 5.4, Fig. 4)",
                              description="Make a blind listening-test kit from two runs (a web page that works "
                              "offline, the videos and the key), then score the listeners' response sheets.",
                              epilog=examples("talkinghead abtest make runA/ runB/ --corpus corpus/ -o kit/",
                                              "talkinghead abtest score kit/ alice.csv bob.csv"))
    sub = p.add_subparsers(dest="abtest", metavar="STEP", required=True)
    m = sub.add_parser("make", help="render N test utterances with both systems and write the test page",
                       description="Draws N utterances of the corpus split, renders each with both systems into "
                       "its recording with the original audio, and writes DIR/index.html, DIR/videos/ and "
                       "DIR/key.json (left/right randomised and balanced). Open index.html in a browser.",
                       epilog=examples("talkinghead abtest make run_blstm/ run_hmm/ --corpus corpus/ --n 20 -o kit/"))
    m.add_argument("run_a", type=Path, metavar="RUN_A", help="run directory of system A")
    m.add_argument("run_b", type=Path, metavar="RUN_B", help="run directory of system B")
    m.add_argument("--corpus", type=Path, required=True, help="corpus the utterances come from")
    m.add_argument("--n", type=int_range(1), default=10, help="number of trials (default 10)")
    m.add_argument("--seed", type=int_range(0), default=0, help="seed of the utterances and sides (default 0)")
    m.add_argument("--split", choices=("train", "valid", "test"), default="test", help="corpus split (default test)")
    m.add_argument("--blend", default="feather", choices=BLENDS, help="how the lower face is stitched in (feather)")
    m.add_argument("--overwrite", action="store_true", help="replace an earlier kit in DIR")
    m.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="kit directory")
    m.add_argument("--no-progress", action="store_true", help="no progress bars (for logs and scripts)")
    m.set_defaults(func=_make)

    s = sub.add_parser("score", help="score response sheets against the kit's key",
                       description="Maps each answer (left/neutral/right) through DIR/key.json, prints the "
                       "preference percentages (as in Fig. 4), a two-sided binomial test of A against B with "
                       "ties excluded and its Clopper-Pearson 95% interval, per-listener counts and the rate of "
                       "choosing the left side; writes DIR/score.json.",
                       epilog=examples("talkinghead abtest score kit/ responses/*.csv"))
    s.add_argument("kit", type=Path, metavar="DIR", help="kit directory (with key.json)")
    s.add_argument("responses", type=Path, nargs="+", metavar="responses.csv", help="response sheets")
    s.set_defaults(func=_score)


def _make(args) -> int:
    key = make_kit(args.run_a, args.run_b, args.corpus, args.output, n=args.n, seed=args.seed, split=args.split,
                   blend=args.blend, overwrite=args.overwrite, progress=not args.no_progress)
    n_left_a = sum(t["left"] == "A" for t in key["trials"])
    print(f"wrote {args.output / PAGE_FILE}: {args.n} trials, A = {key['systems']['A']} (left in {n_left_a}), "
          f"B = {key['systems']['B']} (left in {args.n - n_left_a})")
    print(f"open it in a browser; score the saved sheets with: talkinghead abtest score {args.output} "
          f"responses-*.csv")
    return 0


def _fmt(x, spec: str = ".3g") -> str:
    return "-" if x is None else format(x, spec)


def _score(args) -> int:
    r = score_kit(args.kit, args.responses)
    a, b = r["systems"]["A"], r["systems"]["B"]
    print(f"{r['n']} answers from {len(r['listeners'])} listener(s)")
    print(f"preference (Fig. 4): A = {a} {r['A']:.1f} %, neutral {r['neutral']:.1f} %, B = {b} {r['B']:.1f} %")
    print(f"paper (Fig. 4): BLSTM {PAPER_FIG4['BLSTM']} %, neutral {PAPER_FIG4['neutral']} %, HMM {PAPER_FIG4['HMM']} %")
    ci = r["ci95"]
    print(f"A against B, ties excluded: {r['counts']['A']} of {r['n_decisive']} prefer A; two-sided binomial "
          f"p = {_fmt(r['p_value'])}; P(A) 95 % CI (Clopper-Pearson) "
          + (f"[{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "-"))
    print(f"{'listener':<20} {'A':>4} {'neutral':>8} {'B':>4} {'left rate':>10}  missing")
    for name, row in r["listeners"].items():
        missing = ",".join(map(str, row["missing_trials"])) or "-"
        print(f"{name:<20} {row['A']:>4} {row['neutral']:>8} {row['B']:>4} {_fmt(row['left_rate'], '.2f'):>10}  "
              f"{missing}")
    print(f"{'all':<20} {r['counts']['A']:>4} {r['counts']['neutral']:>8} {r['counts']['B']:>4} "
          f"{_fmt(r['left_rate'], '.2f'):>10}")
    print(f"wrote {Path(args.kit) / SCORE_FILE}")
    return 0
