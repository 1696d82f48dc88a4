"""The autograder of the BPTT exercises: every tensor a student's function returns is compared
with the expected values (:mod:`talkinghead.nn.reference` on fixed, seeded inputs) and, for
gradients, with central differences, and what is wrong is said per tensor.

Thresholds are CS231n's: a relative error ``|a − e| / max(1e-8, |a| + |e|)`` (the worst element
of a tensor) of at most 1e-8 for the step functions and values (they compute the same
floating-point expression as the reference), and at most 1e-7 for gradients against central
differences over whole sequences (the fourth-order stencil of :mod:`talkinghead.nn.gradcheck`;
the reference itself reaches ~1e-10 there).  A failing tensor gets the index and the two values
of its worst element and, where the pattern of the error says more, a hint: only padded frames
wrong (the masking rule L7/B1), one gate block wrong or two swapped, a constant factor or sign,
right on the first step BPTT visits but wrong before it (what flows back through time, B8/B9).

>>> from talkinghead.learn.workspace import solutions_module
>>> from talkinghead.learn.grader import grade
>>> grade(solutions_module(), "step_forward").passed
True
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from talkinghead.nn import reference as R
from talkinghead.nn.gradcheck import numeric_gradient, relative_error

__all__ = ["STEP_TOL", "GRAD_TOL", "Exercise", "EXERCISES", "TensorResult", "ExerciseResult", "grade",
           "grade_all", "compare"]

STEP_TOL = 1e-8     # values and step functions (CS231n's threshold)
GRAD_TOL = 1e-7     # gradients of whole sequences against central differences
GATES = "ifgo"


# ---------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------

@dataclass
class TensorResult:
    """One tensor of one exercise: its name, the worst relative error against the expected
    values (and against central differences, for gradients), the thresholds, and what is wrong."""

    name: str
    passed: bool
    error: float = float("nan")
    numeric_error: float | None = None
    message: str = ""

    def line(self) -> str:
        mark = "PASS" if self.passed else "FAIL"
        nums = "" if np.isnan(self.error) else f"rel. error {self.error:.1e}"
        if self.numeric_error is not None:
            nums += f", against central differences {self.numeric_error:.1e}"
        text = f"  {mark} {self.name:<14} {nums}"
        return text + (f"\n       {self.message}" if self.message else "")


@dataclass
class ExerciseResult:
    """The result of one exercise: its rows, or the exception the student's code raised."""

    exercise: str
    rows: list = field(default_factory=list)
    problem: str = ""

    @property
    def passed(self) -> bool:
        return not self.problem and bool(self.rows) and all(r.passed for r in self.rows)

    def __str__(self) -> str:
        ex = EXERCISES[self.exercise]
        lines = [f"exercise {self.exercise}: {ex.title} [{', '.join(ex.functions)}]"]
        if self.problem:
            lines.append(f"  FAIL {self.problem}")
        lines += [r.line() for r in self.rows]
        wrong = sum(not r.passed for r in self.rows)
        verdict = ("passed" if self.passed else "not done yet" if self.problem.startswith("not done")
                   else f"FAILED ({wrong} of {len(self.rows)} tensors wrong)" if wrong else "FAILED")
        lines.append(f"{self.exercise}: {verdict}")
        return "\n".join(lines)


class _Problem(Exception):
    """The student's function could not be graded (missing, raised, returned the wrong thing)."""


def _call(module, name, *args):
    fun = getattr(module, name, None)
    if not callable(fun):
        raise _Problem(f"{name} is missing from the exercise file")
    try:
        return fun(*args)
    except NotImplementedError:
        raise _Problem(f"not done yet: {name} still raises NotImplementedError") from None
    except Exception as exc:          # the student's code may raise anything: report it
        raise _Problem(f"{name} raised {type(exc).__name__}: {exc}") from None


def _unpack(value, n, name):
    if not isinstance(value, tuple) or len(value) != n:
        got = f"a tuple of {len(value)}" if isinstance(value, tuple) else type(value).__name__
        raise _Problem(f"{name} must return a tuple of {n} values, it returned {got}")
    return value


# ---------------------------------------------------------------------------------------------
# Comparing one tensor, with hints
# ---------------------------------------------------------------------------------------------

def _close(a, b, tol) -> bool:
    return a.shape == b.shape and float(np.max(relative_error(a, b), initial=0.0)) <= tol


def _hints(got, want, tol, pad=None, gates=False, visit=None) -> list[str]:
    """What the pattern of the error says.  ``pad``: boolean array over the leading axes, True
    where the frame is padding; ``gates``: axis 0 holds the 4H gate rows; ``visit``: the time
    index BPTT visits first (the error there uses nothing carried back through time)."""
    hints = []
    bad = relative_error(got, want) > tol
    if not np.any(want):
        pass
    elif not np.any(got):
        return ["all zeros: is it computed at all?"]
    elif _close(got, -want, tol):
        return ["the sign is flipped"]
    else:
        k = float(np.sum(got * want) / np.sum(want * want))
        if abs(k) > 1e-6 and _close(got, k * want, 1e-6):
            return [f"off by a constant factor {k:.4g}"]
    if pad is not None and np.any(pad):
        rows = bad.reshape(pad.shape + (-1,)).any(axis=-1)
        if rows.any() and not rows[~pad].any():
            hints.append("wrong only on padded frames (m = 0): a padded step keeps h and c, outputs 0 "
                         "and passes the error on unchanged (L7, B1, B8, B9)")
        elif rows.any() and not rows[pad].any():
            hints.append("right on padded frames, wrong on real ones")
    if gates and got.shape[0] % 4 == 0:
        H = got.shape[0] // 4
        wrong = [GATES[k] for k in range(4) if bad[k * H:(k + 1) * H].any()]
        for a in range(4):
            for b in range(a + 1, 4):
                sa, sb = slice(a * H, (a + 1) * H), slice(b * H, (b + 1) * H)
                if (_close(got[sa], want[sb], tol) and _close(got[sb], want[sa], tol)
                        and not _close(got[sa], want[sa], tol)):
                    return hints + [f"the blocks of gates {GATES[a]} and {GATES[b]} are swapped "
                                    "(order i, f, g, o)"]
        if 0 < len(wrong) < 4:
            hints.append(f"wrong only in the rows of gate{'s' if len(wrong) > 1 else ''} {', '.join(wrong)} "
                         "(blocks of H rows in the order i, f, g, o)")
    if visit is not None and bad.shape[0] > 1:
        per_t = bad.reshape(bad.shape[0], -1).any(axis=1)
        if per_t.any() and not per_t[visit]:
            hints.append(f"right at t = {visit}, where BPTT starts, wrong at earlier steps of the "
                         "recursion: check what is carried back through time (δc: B8, δh: B9)")
    return hints


def compare(name, got, want, tol=STEP_TOL, numeric=None, num_tol=GRAD_TOL, **hint_args) -> TensorResult:
    """One tensor against the expected values ``want`` (and central differences ``numeric``)."""
    want = np.asarray(want, dtype=np.float64)
    if got is None:
        return TensorResult(name, False, message="returned None")
    try:
        got = np.asarray(got, dtype=np.float64)
    except (TypeError, ValueError):
        return TensorResult(name, False, message=f"not an array of numbers: {type(got).__name__}")
    if got.shape != want.shape:
        return TensorResult(name, False, message=f"shape {got.shape}, expected {want.shape}")
    if not np.all(np.isfinite(got)):
        return TensorResult(name, False, message="contains NaN or Inf")
    err = relative_error(got, want)
    worst = float(err.max(initial=0.0))
    num_err = None if numeric is None else float(relative_error(got, numeric).max(initial=0.0))
    passed = worst <= tol and (num_err is None or num_err <= num_tol)
    message = ""
    if not passed:
        j = np.unravel_index(int(np.argmax(err)), err.shape) if err.size else ()
        index = tuple(int(v) for v in j)
        message = f"worst at {index}: yours {got[j]: .6g}, expected {want[j]: .6g} (threshold {tol:g})"
        if worst <= tol:
            message = (f"equals the expected values but not the central differences (threshold {num_tol:g}): "
                       "is the forward pass the one graded?")
        hints = _hints(got, want, tol, **hint_args)
        if hints:
            message += "; " + "; ".join(hints)
    return TensorResult(name, passed, worst, num_err, message)


def _equal(name, got, want) -> TensorResult:
    return TensorResult(name, got == want, message="" if got == want else f"yours {got}, expected {want}")


# ---------------------------------------------------------------------------------------------
# The fixed inputs
# ---------------------------------------------------------------------------------------------

def _step_case(seed=0, B=3, D=4, H=5):
    """One step's inputs: a batch of 3 with the middle row padded, random non-zero biases."""
    rng = np.random.default_rng(seed)
    W_ih, W_hh = rng.standard_normal((4 * H, D)) * 0.5, rng.standard_normal((4 * H, H)) * 0.5
    b = rng.standard_normal(4 * H) * 0.5
    x, h, c = rng.standard_normal((B, D)), rng.standard_normal((B, H)), rng.standard_normal((B, H))
    m = np.array([1.0, 0.0, 1.0])
    return x, h, c, m, W_ih, W_hh, b


def _sequence_case(seed=1, lengths=(5, 2, 4), D=3, H=4):
    """A padded batch of three sequences of lengths 5, 2, 4 (time-major) and random weights."""
    rng = np.random.default_rng(seed)
    T, B = max(lengths), len(lengths)
    mask = (np.arange(T)[:, None] < np.array(lengths)[None, :]).astype(np.float64)
    X = rng.standard_normal((T, B, D)) * mask[..., None]
    W_ih, W_hh = rng.standard_normal((4 * H, D)) * 0.5, rng.standard_normal((4 * H, H)) * 0.5
    b = rng.standard_normal(4 * H) * 0.5
    return X, mask, W_ih, W_hh, b


def _params(W_ih, W_hh, b, reverse):
    s = "_l0_reverse" if reverse else "_l0"
    return {"weight_ih" + s: W_ih, "weight_hh" + s: W_hh, "bias" + s: b}


def _numeric(loss, arrays):
    """Central differences (fourth order, ε = 2e-3) of ``loss()`` for every element of each array."""
    return [numeric_gradient(loss, a, range(a.size)).reshape(a.shape) for a in arrays]


# ---------------------------------------------------------------------------------------------
# The exercises
# ---------------------------------------------------------------------------------------------

def _grade_step_forward(mod):
    x, h, c, m, W_ih, W_hh, b = _step_case()
    out = _unpack(_call(mod, "lstm_step_forward", x, h, c, m, W_ih, W_hh, b), 4, "lstm_step_forward")
    want = R.lstm_step_forward(x, h, c, m, W_ih, W_hh, b)
    pad = m == 0
    return [compare(n, g, w, pad=pad) for n, g, w in zip(("y", "h", "c"), out[:3], want[:3])]


def _grade_step_backward(mod):
    x, h, c, m, W_ih, W_hh, b = _step_case()
    rng = np.random.default_rng(5)
    dy, dh, dc = (rng.standard_normal(h.shape) for _ in range(3))
    cache = _unpack(_call(mod, "lstm_step_forward", x, h, c, m, W_ih, W_hh, b), 4, "lstm_step_forward")[3]
    out = _unpack(_call(mod, "lstm_step_backward", dy, dh, dc, cache), 6, "lstm_step_backward")
    want = R.lstm_step_backward(dy, dh, dc, R.lstm_step_forward(x, h, c, m, W_ih, W_hh, b)[3])[:6]

    def loss():           # E = Σ dy ⊙ y + Σ dh ⊙ h + Σ dc ⊙ c, so ∂E/∂(y, h, c) = (dy, dh, dc)
        y_, h_, c_, _ = R.lstm_step_forward(x, h, c, m, W_ih, W_hh, b)
        return float(np.sum(dy * y_) + np.sum(dh * h_) + np.sum(dc * c_))

    num = _numeric(loss, [x, h, c, W_ih, W_hh, b])
    names = ("dx", "dh_prev", "dc_prev", "dW_ih", "dW_hh", "db")
    pad = m == 0
    hint = [dict(pad=pad), dict(pad=pad), dict(pad=pad), dict(gates=True), dict(gates=True), dict(gates=True)]
    return [compare(n, g, w, numeric=nm, num_tol=STEP_TOL, **k)
            for n, g, w, nm, k in zip(names, out, want, num, hint)]


def _grade_reverse(mod):
    X, mask, W_ih, W_hh, b = _sequence_case()
    params = _params(W_ih, W_hh, b, reverse=True)
    Y_ref, cache_ref = R.lstm_forward(X, mask, params, reverse=True)
    Y, cache = _unpack(_call(mod, "lstm_reverse_forward", X, mask, W_ih, W_hh, b), 2, "lstm_reverse_forward")
    pad = mask == 0
    rows = [compare("Y", Y, Y_ref, pad=pad)]
    fwd = _params(W_ih, W_hh, b, reverse=False)
    naive = R.lstm_forward(X[::-1], None, fwd)[0][::-1]          # a padded array reversed as a whole
    naive_mask = R.lstm_forward(X[::-1], mask[::-1], fwd)[0][::-1]
    if not rows[0].passed and Y is not None and np.shape(Y) == Y_ref.shape:
        if _close(np.asarray(Y) * mask[..., None], naive * mask[..., None], 1e-8):
            rows[0].message += ("; this is the padded array reversed as a whole: a short sequence's "
                                "recursion must start at its own last frame (keep t = T-1 ... 0 and the mask)")
        elif _close(np.asarray(Y), naive_mask, 1e-8):
            rows[0].message += ("; this is the reversed array with the reversed mask: the padding then "
                                "comes first and each sequence's end is at the wrong t")
    rng = np.random.default_rng(6)
    dY = rng.standard_normal(Y_ref.shape) * mask[..., None]
    out = _unpack(_call(mod, "lstm_reverse_backward", dY, cache), 4, "lstm_reverse_backward")
    dX_ref, g = R.lstm_backward(dY, cache_ref)
    want = (dX_ref, g["weight_ih_l0_reverse"], g["weight_hh_l0_reverse"], g["bias_l0_reverse"])

    def loss():
        return float(np.sum(R.lstm_forward(X, mask, params, reverse=True)[0] * dY))

    num = _numeric(loss, [X, W_ih, W_hh, b])
    hint = [dict(pad=pad, visit=0), dict(gates=True), dict(gates=True), dict(gates=True)]
    # visit: for the reverse direction BPTT starts at t = 0 (the forward pass's last step)
    return rows + [compare(n, gt, w, numeric=nm, **k)
                   for n, gt, w, nm, k in zip(("dX", "dW_ih", "dW_hh", "db"), out, want, num, hint)]


def _per_sequence_reversal(X, lengths):
    """Each sequence of ``X (T, B, ...)`` reversed within its own length, padding left at the end."""
    out = np.zeros_like(X)
    for k, n in enumerate(lengths):
        out[:n, k] = X[:n, k][::-1]
    return out


def _add_hint(row, got, candidates):
    """Append the message of the first ``(array, message)`` candidate that ``got`` equals."""
    if row.passed or got is None or np.shape(got) != np.shape(candidates[0][0]):
        return
    for arr, text in candidates:
        if _close(np.asarray(got, dtype=np.float64), arr, 1e-8):
            row.message += "; " + text
            return


def _grade_blstm(mod):
    X, mask, W_ih, W_hh, b = _sequence_case()
    rng = np.random.default_rng(2)
    H, D = W_hh.shape[1], X.shape[2]
    rev = (rng.standard_normal((4 * H, D)) * 0.5, rng.standard_normal((4 * H, H)) * 0.5,
           rng.standard_normal(4 * H) * 0.5)
    fwd = (W_ih, W_hh, b)
    params = {**_params(*fwd, reverse=False), **_params(*rev, reverse=True)}
    lengths = mask.sum(axis=0).astype(int)
    pad = mask == 0

    Xr = _call(mod, "reverse_sequences", X.copy(), lengths)
    rows = [compare("reversed X", Xr, _per_sequence_reversal(X, lengths), pad=pad)]
    _add_hint(rows[0], Xr, [(X[::-1], "this is the padded array reversed as a whole: reverse each sequence "
                                      "within its own length, and leave the padding at the end")])

    Y_ref, cache_ref = R.blstm_forward(X, mask, params)
    Y, _cache = _unpack(_call(mod, "blstm_forward", X, mask, fwd, rev), 2, "blstm_forward")
    row = compare("Y", Y, Y_ref, pad=pad)
    y_f, y_r = Y_ref[..., :H], Y_ref[..., H:]
    _add_hint(row, Y, [
        (np.concatenate([y_r, y_f], axis=2), "the two halves are swapped: Y[..., :H] is the forward direction"),
        (np.concatenate([y_f, _per_sequence_reversal(y_r, lengths)], axis=2),
         "the reverse half is still in reversed time: reverse its outputs back (reverse_sequences)"),
        (np.concatenate([y_f, R.lstm_forward(X[::-1], None, _params(*rev, reverse=False))[0][::-1]], axis=2),
         "the reverse half comes from the padded array reversed as a whole: a short sequence's "
         "recursion must start at its own last frame"),
        (np.concatenate([y_f, R.lstm_forward(X, mask, _params(*rev, reverse=False))[0]], axis=2),
         "the reverse half runs forwards in time: reverse each sequence first"),
        (np.concatenate([y_f, _per_sequence_reversal(R.lstm_forward(X, mask, _params(*rev, reverse=False))[0],
                                                     lengths)], axis=2),
         "the reverse half runs forwards in time over the sequences as given: reverse each sequence "
         "before the scan, not only its outputs after it")])
    rows.append(row)

    dY = np.random.default_rng(9).standard_normal(Y_ref.shape) * mask[..., None]
    out = _unpack(_call(mod, "blstm_backward", dY, _cache), 7, "blstm_backward")
    dX_ref, g = R.blstm_backward(dY, cache_ref)
    dX_f = R.lstm_backward(dY[..., :H], R.lstm_forward(X, mask, params)[1])[0]
    dX_r = dX_ref - dX_f

    def loss():
        return float(np.sum(R.blstm_forward(X, mask, params)[0] * dY))

    arrays = [X, *fwd, *rev]
    num = _numeric(loss, arrays)
    names = ("dX", "dW_ih", "dW_hh", "db", "dW_ih_reverse", "dW_hh_reverse", "db_reverse")
    keys = ("weight_ih_l0", "weight_hh_l0", "bias_l0", "weight_ih_l0_reverse", "weight_hh_l0_reverse",
            "bias_l0_reverse")
    want = [dX_ref] + [g[k] for k in keys]
    hint = [dict(pad=pad)] + [dict(gates=True)] * 6
    grads = [compare(n, gt, w, numeric=nm, **k) for n, gt, w, nm, k in zip(names, out, want, num, hint)]
    _add_hint(grads[0], out[0], [
        (dX_f, "only the forward direction's input error: dX is the sum of both directions'"),
        (dX_r, "only the reverse direction's input error: dX is the sum of both directions'"),
        (dX_f + _per_sequence_reversal(dX_r, lengths),
         "the reverse direction's input error is still in reversed time: reverse it back before adding")])
    return rows + grads


def _grade_dense_sse(mod):
    rng = np.random.default_rng(7)
    T, B, D, N = 4, 3, 5, 2
    mask = np.array([[1, 1, 1], [1, 1, 1], [1, 0, 1], [1, 0, 0]], dtype=np.float64)
    X = rng.standard_normal((T, B, D))
    V = rng.standard_normal((T, B, N))                      # targets non-zero on padding too
    W, b = rng.standard_normal((N, D)), rng.standard_normal(N)
    rows = []
    for act in ("identity", "tanh"):
        p = {"weight": W, "bias": b}
        Y_ref, cache_ref = R.dense_forward(X, p, act)
        Y, cache = _unpack(_call(mod, "dense_forward", X, W, b, act), 2, "dense_forward")
        rows.append(compare(f"Y ({act})", Y, Y_ref))
        dY = R.sse_grad(Y_ref, V, mask)                     # Eq. 13 from the reference
        out = _unpack(_call(mod, "dense_backward", dY, cache), 3, "dense_backward")
        dX_ref, g = R.dense_backward(dY, cache_ref)

        def loss():
            return float(np.sum(R.dense_forward(X, p, act)[0] * dY))

        num = _numeric(loss, [X, W, b])
        for n, gt, w, nm in zip(("dX", "dW", "db"), out, (dX_ref, g["weight"], g["bias"]), num):
            rows.append(compare(f"{n} ({act})", gt, w, numeric=nm, num_tol=STEP_TOL))
    Yhat = rng.standard_normal((T, B, N))
    E = _call(mod, "sse", Yhat, V, mask)
    E_ref = R.sse(Yhat, V, mask)
    row = compare("E", np.asarray(E, dtype=np.float64) if np.isscalar(E) else E, np.asarray(E_ref))
    if not row.passed and np.isscalar(E) and np.isclose(E, R.sse(Yhat, V, None)):
        row.message += "; this sums the padded frames too: Eq. 10 runs over real frames only"
    rows.append(row)
    num = _numeric(lambda: R.sse(Yhat, V, mask), [Yhat])[0]
    rows.append(compare("dE/dYhat", _call(mod, "sse_grad", Yhat, V, mask), R.sse_grad(Yhat, V, mask),
                        numeric=num, num_tol=STEP_TOL, pad=mask == 0))
    return rows


def _grade_momentum(mod):
    rng = np.random.default_rng(8)
    w0, g1, g2 = (rng.standard_normal((3, 4)) for _ in range(3))
    lr, mom = 0.1, 0.9
    v0 = np.zeros_like(w0)
    inputs = (w0.copy(), v0.copy(), g1.copy())
    w1, v1 = _unpack(_call(mod, "momentum_step", *inputs, lr, mom), 2, "momentum_step")
    rows = [TensorResult("inputs", all(np.array_equal(a, b) for a, b in zip(inputs, (w0, v0, g1))),
                         message="" if all(np.array_equal(a, b) for a, b in zip(inputs, (w0, v0, g1)))
                         else "momentum_step changed its input arrays in place; return new ones")]
    w1_ref, v1_ref = R.momentum_sgd_step(w0, v0, g1, lr, mom)
    rows += [compare("w (step 1)", w1, w1_ref), compare("Δw (step 1)", v1, v1_ref)]
    w1_in = w1_ref.copy()
    w2, v2 = _unpack(_call(mod, "momentum_step", w1_in, v1_ref.copy(), g2.copy(), lr, mom), 2, "momentum_step")
    w2_ref, v2_ref = R.momentum_sgd_step(w1_ref, v1_ref, g2, lr, mom)
    r_w, r_v = compare("w (step 2)", w2, w2_ref), compare("Δw (step 2)", v2, v2_ref)
    if not r_w.passed and np.shape(w2) == w2_ref.shape and _close(np.asarray(w2), w1_ref - lr * g2, 1e-8):
        r_w.message += "; this is plain SGD: the velocity m Δw(r−1) of Eq. 11 is missing"
    if not r_v.passed and np.shape(v2) == v2_ref.shape and _close(np.asarray(v2), mom * v1_ref + lr * g2, 1e-8):
        r_v.message += "; Δw(r) = m Δw(r−1) − α ∂E/∂w: the gradient is subtracted"
    return rows + [r_w, r_v]


@dataclass(frozen=True)
class Exercise:
    """One exercise: what it asks, the functions of the exercise file it grades, its grader."""

    name: str
    title: str
    functions: tuple
    grader: object


EXERCISES = {e.name: e for e in [
    Exercise("step_forward", "one LSTM step, (L1)-(L7) with the mask", ("lstm_step_forward",), _grade_step_forward),
    Exercise("step_backward", "BPTT through one step, (B1)-(B9), (G1)-(G4)",
             ("lstm_step_forward", "lstm_step_backward"), _grade_step_backward),
    Exercise("reverse", "the reverse direction over a padded batch, forward and BPTT",
             ("lstm_reverse_forward", "lstm_reverse_backward"), _grade_reverse),
    Exercise("blstm", "a BLSTM layer: both halves concatenated, the reverse one by per-sequence reversal, and BPTT",
             ("reverse_sequences", "blstm_forward", "blstm_backward"), _grade_blstm),
    Exercise("dense_sse", "dense layer and output layer (Eqs. 12, 14, 15), SSE (Eqs. 10, 13)",
             ("dense_forward", "dense_backward", "sse", "sse_grad"), _grade_dense_sse),
    Exercise("momentum", "one momentum SGD step (Eq. 11)", ("momentum_step",), _grade_momentum),
]}


def grade(module, exercise: str) -> ExerciseResult:
    """Grade one exercise (a key of :data:`EXERCISES`) of the exercise module ``module``."""
    result = ExerciseResult(exercise)
    try:
        result.rows = EXERCISES[exercise].grader(module)
    except _Problem as exc:
        result.problem = str(exc)
    return result


def grade_all(module, exercises=None) -> list[ExerciseResult]:
    """Grade ``exercises`` (default all, in order)."""
    return [grade(module, name) for name in (exercises or list(EXERCISES))]
