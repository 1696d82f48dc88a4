"""The bug hunt: one hidden bug planted in a copy of ``talkinghead/nn/reference.py``, found with
a gradient-check report, confirmed by the grader, scored.

``start(DIR, seed)`` draws one of :data:`talkinghead.learn.mutations.REFERENCE_MUTATIONS` from
the seed (the same seed plants the same bug), writes the planted copy ``DIR/reference.py`` and
the game's state ``DIR/hunt.json``.  :func:`report` runs the copy (as it is now: editing it to
test a suspicion is fair) through the checks a careful engineer would run: its outputs against
the library's fast kernels, and its hand-written gradients against central differences of its
own forward pass, per tensor.  :func:`answer` takes a line number of ``DIR/reference.py``.

Score: 100, minus 25 per wrong answer and 20 per hint (the first names the function, the second
the equation); at least 0; giving up (:func:`reveal`) scores 0.  A directory keeps a running game:
once a round is over, :func:`next_round` plants a new bug (a seed drawn from the seeds played so
far, preferring a bug not yet played), and :func:`status` shows every round's score and the total.
"""

from __future__ import annotations

import json
import secrets
from pathlib import Path

import numpy as np

from talkinghead.errors import ExerciseError
from talkinghead.fileio import atomic_write, write_json
from talkinghead.learn.mutations import REFERENCE_MUTATIONS, mutated_line, plant, reference_source
from talkinghead.learn.workspace import load_module
from talkinghead.nn import functional as Fn
from talkinghead.nn import loss as nn_loss
from talkinghead.nn.gradcheck import GradcheckReport, TensorCheck, numeric_gradient, relative_error

__all__ = ["FORMAT", "WRONG_ANSWER", "HINT", "mutation_for_seed", "total_text", "start", "next_seed", "next_round",
           "report", "hint", "answer", "reveal", "status", "score"]

FORMAT, VERSION = "talkinghead-bughunt", 2
WRONG_ANSWER, HINT = 25, 20           # points lost
OK = 1e-6                             # a tensor whose worst relative error is above this is wrong
STATE, COPY = "hunt.json", "reference.py"

# hunt.json holds every round played in the directory, the current one last:
#   {"format": FORMAT, "version": 2, "rounds": [{"seed", "status", "wrong", "hints"}, ...]}
# status is "open", "solved" or "revealed".  Version 1 (one round, its fields at the top level)
# is read as a game of one round.


def mutation_for_seed(seed: int):
    """The mutation a seed plants: ``np.random.default_rng(seed)`` draws its index."""
    return REFERENCE_MUTATIONS[int(np.random.default_rng(seed).integers(len(REFERENCE_MUTATIONS)))]


def score(round_: dict) -> int:
    """One round's score: 100 − 25 per wrong answer − 20 per hint, at least 0; 0 after giving up."""
    if round_["status"] == "revealed":
        return 0
    return max(0, 100 - WRONG_ANSWER * len(round_["wrong"]) - HINT * round_["hints"])


def total_text(rounds: list[dict]) -> str:
    """The running score of a game as text: ``total S of 100·n over n rounds``."""
    n = len(rounds)
    return f"total {sum(score(r) for r in rounds)} of {100 * n} over {n} round{'s' if n > 1 else ''}"


def _new_round(seed: int) -> dict:
    return {"seed": int(seed), "status": "open", "wrong": [], "hints": 0}


def _plant(directory: Path, seed: int) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    with atomic_write(directory / COPY, "w") as fh:
        fh.write(plant(reference_source(), mutation_for_seed(seed)))


def start(directory, seed: int | None = None, overwrite: bool = False) -> dict:
    """Plant a bug (drawn from ``seed``; a fresh seed is drawn and recorded when None) in
    ``directory/reference.py`` and start a game of one round in ``directory/hunt.json``.
    Returns the round."""
    directory = Path(directory)
    if (directory / STATE).exists() and not overwrite:
        raise ExerciseError(f"{directory / STATE} exists: a hunt is going on there (play the next round with: "
                            f"talkinghead learn hunt next {directory}; or pass --force to start over)")
    seed = secrets.randbelow(2 ** 31) if seed is None else int(seed)
    _plant(directory, seed)
    game = {"format": FORMAT, "version": VERSION, "rounds": [_new_round(seed)]}
    write_json(directory / STATE, game)
    return game["rounds"][-1]


def next_seed(game: dict) -> int:
    """The seed of the next round, drawn from the seeds played so far (so a game started with a
    seed replays the same rounds): the first draw of ``np.random.default_rng(seeds)`` whose bug
    has not been planted in this game yet, or any draw once all of them have."""
    played = [r["seed"] for r in game["rounds"]]
    seen = {mutation_for_seed(s).name for s in played}
    rng = np.random.default_rng(played)
    fresh = len(seen) < len(REFERENCE_MUTATIONS)
    while True:
        seed = int(rng.integers(2 ** 31))
        if not fresh or mutation_for_seed(seed).name not in seen:
            return seed


def next_round(directory, seed: int | None = None) -> dict:
    """Start the next round of the game in ``directory``: plant a new bug (from ``seed``, or from
    :func:`next_seed`) in ``directory/reference.py``.  The current round must be over (answered
    right, or given up with :func:`reveal`).  Returns the new round."""
    directory = Path(directory)
    game = _load(directory)
    current = game["rounds"][-1]
    if current["status"] == "open":
        raise ExerciseError(f"{directory / STATE}: round {len(game['rounds'])} is still open; answer it or give up "
                            f"(talkinghead learn hunt reveal {directory}) before the next round")
    seed = next_seed(game) if seed is None else int(seed)
    _plant(directory, seed)
    game["rounds"].append(_new_round(seed))
    write_json(directory / STATE, game)
    return game["rounds"][-1]


def _check_round(path, i, r) -> None:
    ok = (isinstance(r, dict) and isinstance(r.get("seed"), int) and r.get("status") in ("open", "solved", "revealed")
          and isinstance(r.get("wrong"), list) and isinstance(r.get("hints"), int))
    if not ok:
        raise ExerciseError(f"{path}: round {i} is damaged (it needs seed, status, wrong and hints)")


def _load(directory) -> dict:
    path = Path(directory) / STATE
    if not path.is_file():
        raise ExerciseError(f"{path}: no bug hunt here (start one with: talkinghead learn hunt start {directory})")
    try:
        game = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ExerciseError(f"{path}, line {exc.lineno}: not valid JSON ({exc.msg})") from exc
    if not isinstance(game, dict) or game.get("format") != FORMAT or game.get("version") not in (1, VERSION):
        raise ExerciseError(f"{path}: not a {FORMAT} file of version 1 or {VERSION}")
    if game["version"] == 1:                                           # one round, at the top level
        game = {"format": FORMAT, "version": VERSION,
                "rounds": [{k: game.get(k) for k in ("seed", "status", "wrong", "hints")}]}
    if not isinstance(game.get("rounds"), list) or not game["rounds"]:
        raise ExerciseError(f"{path}: no rounds in this bug hunt")
    for i, r in enumerate(game["rounds"], 1):
        _check_round(path, i, r)
    return game


def _save(directory, game) -> None:
    write_json(Path(directory) / STATE, game)


def status(directory) -> dict:
    """The current round (``seed``, ``status``, ``wrong``, ``hints``, ``score``), with
    ``round`` (its number, from 1), ``rounds`` (every round with its score) and ``total`` (the
    sum of the rounds' scores, out of 100 per round)."""
    game = _load(directory)
    rounds = [dict(r, round=i, score=score(r)) for i, r in enumerate(game["rounds"], 1)]
    return dict(rounds[-1], rounds=rounds, total=sum(r["score"] for r in rounds))


def _answer_line(round_) -> int:
    return mutated_line(reference_source(), mutation_for_seed(round_["seed"]))


def hint(directory) -> str:
    """The next hint of the current round (the function, then the equation), for 20 points each."""
    game = _load(directory)
    r = game["rounds"][-1]
    m = mutation_for_seed(r["seed"])
    if r["status"] == "open" and r["hints"] < 2:
        r["hints"] += 1
        _save(directory, game)
    shown = [f"the bug is in {m.function}()", f"it breaks {m.label} (docs/nn.md)"][: max(r["hints"], 1)]
    return "; ".join(shown) + f"  (score now {score(r)})"


def answer(directory, line: int) -> tuple[bool, str]:
    """Check the student's answer for the current round, a line number of ``directory/reference.py``."""
    game = _load(directory)
    r = game["rounds"][-1]
    m = mutation_for_seed(r["seed"])
    right = _answer_line(r)
    if r["status"] != "open":
        return line == right, (f"this round is over ({r['status']}, score {score(r)}); play the next one with: "
                               f"talkinghead learn hunt next {directory}")
    if line == right:
        r["status"] = "solved"
        _save(directory, game)
        return True, (f"right: line {right} is the bug ({m.label}): {m.what}.\n"
                      f"  planted: {m.bad.strip()}\n  correct: {m.good.strip()}\nscore {score(r)}; "
                      f"{total_text(game['rounds'])}")
    if line not in r["wrong"]:
        r["wrong"].append(int(line))
        _save(directory, game)
    return False, f"not line {line}: keep looking (score now {score(r)})"


def reveal(directory) -> str:
    """Give up the current round: the line and the bug (score 0 for the round)."""
    game = _load(directory)
    r = game["rounds"][-1]
    m = mutation_for_seed(r["seed"])
    if r["status"] == "open":
        r["status"] = "revealed"
        _save(directory, game)
    return (f"line {_answer_line(r)} ({m.function}, {m.label}): {m.what}.\n  planted: {m.bad.strip()}\n"
            f"  correct: {m.good.strip()}\nscore {score(r)}; {total_text(game['rounds'])}")


# ---------------------------------------------------------------------------------------------
# The report: what the student sees
# ---------------------------------------------------------------------------------------------

def _case(seed=3, lengths=(3, 1, 2), D=2, H=2, N=2):
    rng = np.random.default_rng(seed)
    T, B = max(lengths), len(lengths)
    mask = np.arange(T)[:, None] < np.array(lengths)[None, :]
    X = rng.standard_normal((T, B, D)) * mask[..., None]
    params = {}
    for s in ("_l0", "_l0_reverse"):
        params.update({f"weight_ih{s}": rng.standard_normal((4 * H, D)) * 0.5,
                       f"weight_hh{s}": rng.standard_normal((4 * H, H)) * 0.5,
                       f"bias{s}": rng.standard_normal(4 * H) * 0.5})
        params.update({f"weight_c{k}{s}": rng.standard_normal(H) * 0.5 for k in "ifo"})
    h0, c0 = rng.standard_normal((2, B, H)), rng.standard_normal((2, B, H))
    dense = {"weight": rng.standard_normal((N, D)), "bias": rng.standard_normal(N)}
    V = rng.standard_normal((T, B, N))             # targets non-zero on padded frames too
    R = rng.standard_normal((T, B, H))
    return X, mask, params, h0, c0, dense, V, R


def _row(name, a, n) -> TensorCheck:
    err = relative_error(a, n)
    j = np.unravel_index(int(np.argmax(err)), err.shape)
    return TensorCheck(name, a.shape, a.size, a.size, float(err[j]), tuple(int(v) for v in j), float(a[j]),
                       float(n[j]))


def _lstm_check(M, X, mask, params, h0, c0, R, reverse) -> GradcheckReport:
    k = int(reverse)
    names = [n for n in params if n.endswith("_reverse") == reverse]
    p = {n: params[n] for n in names}
    h, c = h0[k].copy(), c0[k].copy()

    def loss():
        return float(np.sum(M.lstm_forward(X, mask, p, reverse=reverse, h0=h, c0=c)[0] * R))

    dX, grads = M.lstm_backward(R, M.lstm_forward(X, mask, p, reverse=reverse, h0=h, c0=c)[1])
    s = "_l0_reverse" if reverse else "_l0"
    rep = GradcheckReport(description=f"lstm_forward/lstm_backward, reverse={reverse}, peepholes, given h0 "
                          f"and c0, loss sum(Y * R), masked lengths {[int(v) for v in mask.sum(0)]}")
    for name, arr, a in [(n, p[n], grads.get(n)) for n in names] + [("h0" + s, h, grads.get("h0" + s)),
                                                                      ("c0" + s, c, grads.get("c0" + s)),
                                                                      ("input", X, dX)]:
        n = numeric_gradient(loss, arr, range(arr.size)).reshape(arr.shape)
        rep.checks.append(_row(name, np.zeros_like(n) if a is None else np.asarray(a, dtype=np.float64), n))
    return rep


def _dense_check(M, X, mask, dense, V) -> GradcheckReport:
    def loss():
        return M.sse(M.dense_forward(X, dense, "tanh")[0], V, mask)

    Y, cache = M.dense_forward(X, dense, "tanh")
    dX, g = M.dense_backward(M.sse_grad(Y, V, mask), cache)
    rep = GradcheckReport(description="dense_forward (tanh) -> sse: dense_backward(sse_grad), loss sse, masked")
    for name, arr, a in [("weight", dense["weight"], g["weight"]), ("bias", dense["bias"], g["bias"]),
                         ("input", X, dX)]:
        rep.checks.append(_row(name, np.asarray(a, dtype=np.float64),
                               numeric_gradient(loss, arr, range(arr.size)).reshape(arr.shape)))
    Yhat = Y.copy()
    rep.checks.append(_row("Yhat (sse_grad)", np.asarray(M.sse_grad(Yhat, V, mask), dtype=np.float64),
                           numeric_gradient(lambda: M.sse(Yhat, V, mask), Yhat, range(Yhat.size)).reshape(Yhat.shape)))
    return rep


def _outputs(M, X, mask, params, dense, V) -> list[tuple[str, float]]:
    rows = []
    for reverse in (False, True):
        p = {n: v for n, v in params.items() if n.endswith("_reverse") == reverse}
        ours = M.lstm_forward(X, mask, p, reverse=reverse)[0]
        lib = Fn.lstm_forward(X, mask, p, reverse=reverse)[0]
        rows.append((f"lstm_forward (reverse={reverse})", float(np.abs(ours - lib).max())))
    ours = M.dense_forward(X, dense, "tanh")[0]
    rows.append(("dense_forward (tanh)", float(np.abs(ours - Fn.dense_forward(X, dense, "tanh")[0]).max())))
    rows.append(("sse", abs(M.sse(ours, V, mask) - nn_loss.sse(ours, V, mask))))
    return rows


def report(directory) -> str:
    """The checks of ``directory/reference.py`` as text: outputs against the library's kernels,
    then one gradient-check table per function group (the worst element of every tensor)."""
    path = Path(directory) / COPY
    _load(directory)
    M = load_module(path)
    X, mask, params, h0, c0, dense, V, R = _case()
    lines = [f"bug hunt: {path}", "", "1. outputs against the library's fast kernels (talkinghead.nn.functional), "
             "max |difference| on a masked batch"]
    for name, diff in _outputs(M, X, mask, params, dense, V):
        lines.append(f"   {name:<32} {diff:9.2e}  {'ok' if diff < 1e-10 else 'DIFFERENT'}")
    lines += ["", "2. hand-written gradients against central differences of the copy's own forward pass"]
    for rep in (_lstm_check(M, X, mask, params, h0, c0, R, False), _lstm_check(M, X, mask, params, h0, c0, R, True),
                _dense_check(M, X, mask, dense, V)):
        wrong = [f"{c.name} WRONG" for c in rep.checks if c.worst > OK]
        lines += ["", str(rep), "   " + (", ".join(wrong) if wrong else "all ok")]
    lines += ["", "A gradient check compares the backward pass with the forward pass it belongs to; the first "
              "section tells whether the forward pass itself is right.  Which tensors are wrong, and where "
              "(index: (t, b, j) for inputs, gate rows i, f, g, o in blocks of H for weights), points to the line."]
    return "\n".join(lines)
