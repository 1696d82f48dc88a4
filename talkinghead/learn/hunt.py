"""The bug hunt: one hidden bug planted in a copy of ``talkinghead/nn/reference.py``, found with
a gradient-check report, confirmed by the grader, scored.

``start(DIR, seed)`` draws one of :data:`talkinghead.learn.mutations.REFERENCE_MUTATIONS` from
the seed (the same seed plants the same bug), writes the planted copy ``DIR/reference.py`` and
the game's state ``DIR/hunt.json``.  :func:`report` runs the copy (as it is now: editing it to
test a suspicion is fair) through the checks a careful engineer would run: its outputs against
the library's fast kernels, and its hand-written gradients against central differences of its
own forward pass, per tensor.  :func:`answer` takes a line number of ``DIR/reference.py``.

Score: 100, minus 25 per wrong answer and 20 per hint (the first names the function, the second
the equation); at least 0; giving up (:func:`reveal`) scores 0.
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

__all__ = ["FORMAT", "WRONG_ANSWER", "HINT", "mutation_for_seed", "start", "report", "hint", "answer", "reveal",
           "status", "score"]

FORMAT, VERSION = "talkinghead-bughunt", 1
WRONG_ANSWER, HINT = 25, 20           # points lost
OK = 1e-6                             # a tensor whose worst relative error is above this is wrong
STATE, COPY = "hunt.json", "reference.py"


def mutation_for_seed(seed: int):
    """The mutation a seed plants: ``np.random.default_rng(seed)`` draws its index."""
    return REFERENCE_MUTATIONS[int(np.random.default_rng(seed).integers(len(REFERENCE_MUTATIONS)))]


def score(state: dict) -> int:
    """100 − 25 per wrong answer − 20 per hint, at least 0; 0 after giving up."""
    if state["status"] == "revealed":
        return 0
    return max(0, 100 - WRONG_ANSWER * len(state["wrong"]) - HINT * state["hints"])


def start(directory, seed: int | None = None, overwrite: bool = False) -> dict:
    """Plant a bug (drawn from ``seed``; a fresh seed is drawn and recorded when None) in
    ``directory/reference.py`` and start a game in ``directory/hunt.json``.  Returns the state."""
    directory = Path(directory)
    if (directory / STATE).exists() and not overwrite:
        raise ExerciseError(f"{directory / STATE} exists: a hunt is going on there (pass --force to start over)")
    seed = secrets.randbelow(2 ** 31) if seed is None else int(seed)
    planted = plant(reference_source(), mutation_for_seed(seed))
    directory.mkdir(parents=True, exist_ok=True)
    with atomic_write(directory / COPY, "w") as fh:
        fh.write(planted)
    state = {"format": FORMAT, "version": VERSION, "seed": seed, "status": "open", "wrong": [], "hints": 0}
    write_json(directory / STATE, state)
    return state


def _load(directory) -> dict:
    path = Path(directory) / STATE
    if not path.is_file():
        raise ExerciseError(f"{path}: no bug hunt here (start one with: talkinghead learn hunt start {directory})")
    try:
        state = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ExerciseError(f"{path}, line {exc.lineno}: not valid JSON ({exc.msg})") from exc
    if not isinstance(state, dict) or state.get("format") != FORMAT or state.get("version") != VERSION:
        raise ExerciseError(f"{path}: not a {FORMAT} file of version {VERSION}")
    return state


def status(directory) -> dict:
    """The game's state, with its ``score``."""
    state = _load(directory)
    return dict(state, score=score(state))


def _answer_line(state) -> int:
    m = mutation_for_seed(state["seed"])
    return mutated_line(reference_source(), m)


def hint(directory) -> str:
    """The next hint (the function, then the equation), for 20 points each."""
    state = _load(directory)
    m = mutation_for_seed(state["seed"])
    if state["status"] == "open" and state["hints"] < 2:
        state["hints"] += 1
        write_json(Path(directory) / STATE, state)
    shown = [f"the bug is in {m.function}()", f"it breaks {m.label} (docs/nn.md)"][: max(state["hints"], 1)]
    return "; ".join(shown) + f"  (score now {score(state)})"


def answer(directory, line: int) -> tuple[bool, str]:
    """Check the student's answer, a line number of ``directory/reference.py``."""
    state = _load(directory)
    m = mutation_for_seed(state["seed"])
    right = _answer_line(state)
    if state["status"] != "open":
        return line == right, f"this hunt is over ({state['status']}, score {score(state)}); start a new one"
    if line == right:
        state["status"] = "solved"
        write_json(Path(directory) / STATE, state)
        return True, (f"right: line {right} is the bug ({m.label}): {m.what}.\n"
                      f"  planted: {m.bad.strip()}\n  correct: {m.good.strip()}\nscore {score(state)}")
    if line not in state["wrong"]:
        state["wrong"].append(int(line))
        write_json(Path(directory) / STATE, state)
    return False, f"not line {line}: keep looking (score now {score(state)})"


def reveal(directory) -> str:
    """Give up: the line and the bug (score 0)."""
    state = _load(directory)
    m = mutation_for_seed(state["seed"])
    if state["status"] == "open":
        state["status"] = "revealed"
        write_json(Path(directory) / STATE, state)
    return (f"line {_answer_line(state)} ({m.function}, {m.label}): {m.what}.\n  planted: {m.bad.strip()}\n"
            f"  correct: {m.good.strip()}\nscore {score(state)}")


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
