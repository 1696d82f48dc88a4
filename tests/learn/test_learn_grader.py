"""talkinghead.learn.grader: the built-in solutions pass every exercise; planted wrong solutions
(one-line edits of the solutions, talkinghead.learn.mutations) fail with the message that names
what is wrong; the fixed inputs still give the pinned expected values."""

import types

import numpy as np
import pytest

from talkinghead.learn import grader as G
from talkinghead.learn.mutations import Mutation, module_from_source, plant
from talkinghead.learn.workspace import solutions_module, template_text
from talkinghead.nn import reference as R


def _wrong(good, bad):
    """The solutions with one planted bug, as a module."""
    src = plant(template_text(solutions=True), Mutation("student", "", "", good, bad, ""))
    return module_from_source(src, "wrong_solution")


def _rows(result):
    return {r.name: r for r in result.rows}


def test_the_solutions_pass_every_exercise():
    results = G.grade_all(solutions_module())
    assert [r.exercise for r in results] == list(G.EXERCISES)
    for r in results:
        assert r.passed, str(r)
        assert "passed" in str(r).splitlines()[-1]
    worst = max(row.error for r in results for row in r.rows if not np.isnan(row.error))
    assert worst <= G.STEP_TOL


def test_the_reference_itself_passes_through_the_exercise_signatures():
    """talkinghead.nn.reference, wrapped to the exercise file's signatures, passes every exercise."""
    def unpack(names):
        return lambda out: (out[0], *(out[1][n] for n in names))

    reverse = unpack(["weight_ih_l0_reverse", "weight_hh_l0_reverse", "bias_l0_reverse"])
    dense = unpack(["weight", "bias"])
    mod = types.SimpleNamespace(
        lstm_step_forward=R.lstm_step_forward,
        lstm_step_backward=lambda dy, dh, dc, cache: R.lstm_step_backward(dy, dh, dc, cache)[:6],
        lstm_reverse_forward=lambda X, mask, W_ih, W_hh, b: R.lstm_forward(X, mask, G._params(W_ih, W_hh, b, True),
                                                                            reverse=True),
        lstm_reverse_backward=lambda dY, cache: reverse(R.lstm_backward(dY, cache)),
        dense_forward=lambda X, W, b, act: R.dense_forward(X, {"weight": W, "bias": b}, act),
        dense_backward=lambda dY, cache: dense(R.dense_backward(dY, cache)),
        sse=R.sse, sse_grad=R.sse_grad, momentum_step=R.momentum_sgd_step,
        reverse_sequences=_reverse_by_index,
        blstm_forward=lambda X, mask, fwd, rev: R.blstm_forward(X, mask, {**G._params(*fwd, False),
                                                                          **G._params(*rev, True)}),
        blstm_backward=lambda dY, cache: (lambda o: (o[0], *(o[1][k] for k in BLSTM_KEYS)))(R.blstm_backward(dY, cache)))
    assert all(r.passed for r in G.grade_all(mod))


BLSTM_KEYS = ("weight_ih_l0", "weight_hh_l0", "bias_l0", "weight_ih_l0_reverse", "weight_hh_l0_reverse",
              "bias_l0_reverse")


def _reverse_by_index(X, lengths):
    """Per-sequence reversal written as a gather: frame t of sequence b comes from lengths[b]-1-t."""
    t, n = np.arange(X.shape[0])[:, None], np.asarray(lengths)[None, :]
    src = np.where(t < n, n - 1 - t, t)
    return np.where((t < n)[(...,) + (None,) * (X.ndim - 2)], X[src, np.arange(X.shape[1])[None, :]], 0.0)


def test_the_stubs_are_not_done_yet():
    stubs = module_from_source(template_text(solutions=False), "stubs")
    for r in G.grade_all(stubs):
        assert not r.passed and r.problem.startswith("not done yet"), str(r)
        assert str(r).endswith("not done yet")


def test_the_fixed_inputs_give_the_pinned_values():
    """The expected values are the reference's on fixed, seeded inputs; pinned here so that a
    change of the inputs or of the reference cannot move them unnoticed."""
    x, h, c, m, W_ih, W_hh, b = G._step_case()
    h1 = R.lstm_step_forward(x, h, c, m, W_ih, W_hh, b)[1]
    np.testing.assert_allclose(h1[0], [-0.13855180453311972, -0.05541036542870909, -0.6818798371851331,
                                       -0.0035461297413725977, -0.20940333453947124], rtol=1e-12)
    X, mask, W_ih, W_hh, b = G._sequence_case()
    Y = R.lstm_forward(X, mask, G._params(W_ih, W_hh, b, True), reverse=True)[0]
    np.testing.assert_allclose(Y[0, :, 0], [0.1058491593701955, 0.0689679072721308, 0.09121416618600157], rtol=1e-12)


# (exercise, planted edit of the solution, tensor that must fail, words its message must contain,
#  tensors that must still pass)
WRONG = [
    ("step_forward", ("h = m * h_new + (1 - m) * h_prev", "h = h_new"), "h", "wrong only on padded frames", ["y", "c"]),
    ("step_forward", ("y = m * h_new", "y = h_new"), "y", "wrong only on padded frames", ["h", "c"]),
    ("step_forward", ("z_i, z_f, z_g, z_o = np.split", "z_f, z_i, z_g, z_o = np.split"), "c", "worst at", []),
    ("step_backward", ("[dz_i, dz_f, dz_g, dz_o]", "[dz_f, dz_i, dz_g, dz_o]"), "dW_ih",
     "gates i and f are swapped", ["dc_prev"]),
    ("step_backward", ("dz_g = dc_new * i * (1 - g ** 2)", "dz_g = dc_new * i * (1 - g)"), "db",
     "wrong only in the rows of gate g", ["dc_prev"]),
    ("step_backward", ("dc_prev = (1 - m) * dc + dc_new * f", "dc_prev = (1 - m) * dc"), "dc_prev", "worst at",
     ["dx", "dh_prev", "dW_ih", "dW_hh", "db"]),
    ("step_backward", ("dh_prev = (1 - m) * dh + dz @ W_hh", "dh_prev = dz @ W_hh"), "dh_prev",
     "wrong only on padded frames", ["dx", "dc_prev", "db"]),
    ("step_backward", ("dz.sum(axis=0)", "dz.mean(axis=0)"), "db", "constant factor 0.3333", ["dW_ih"]),
    ("step_backward", ("return dz @ W_ih,", "return -(dz @ W_ih),"), "dx", "sign is flipped", ["db"]),
    ("reverse", ("caches[t] = lstm_step_forward(X[t], h, c, mask[t],", "caches[t] = lstm_step_forward(X[t], h, c, 1,"),
     "Y", "padded array reversed as a whole", []),
    ("reverse", ("lstm_step_backward(dY[t], dh, dc, caches[t])", "lstm_step_backward(dY[t], 0 * dh, 0 * dc, caches[t])"),
     "dX", "right at t = 0, where BPTT starts", ["Y"]),
    ("blstm", ("    return out\n", "    return X[::-1]\n"), "reversed X", "padded array reversed as a whole", []),
    ("blstm", ("[Y_f, reverse_sequences(Y_r, lengths)]", "[reverse_sequences(Y_r, lengths), Y_f]"), "Y",
     "the two halves are swapped", ["reversed X"]),
    ("blstm", ("[Y_f, reverse_sequences(Y_r, lengths)]", "[Y_f, Y_r]"), "Y", "still in reversed time",
     ["reversed X", "dX", "dW_ih_reverse", "db_reverse"]),
    ("blstm", ("lstm_scan_forward(reverse_sequences(X, lengths), mask, *rev)", "lstm_scan_forward(X, mask, *rev)"),
     "Y", "runs forwards in time", ["reversed X", "dW_ih", "db"]),
    ("blstm", ("return (dX_f + reverse_sequences(dX_r, lengths),", "return (dX_f,"), "dX",
     "only the forward direction's input error", ["Y", "dW_ih", "dW_ih_reverse"]),
    ("blstm", ("dX_f + reverse_sequences(dX_r, lengths)", "dX_f + dX_r"), "dX", "still in reversed time",
     ["Y", "dW_ih_reverse", "db_reverse"]),
    ("blstm", ("lstm_scan_backward(reverse_sequences(dY[..., H:], lengths), cache_r)",
               "lstm_scan_backward(dY[..., H:], cache_r)"), "dW_ih_reverse", "worst at", ["Y", "dW_ih", "db"]),
    ("dense_sse", ("dY * (1 - Y ** 2)", "dY * (1 - Y)"), "dX (tanh)", "worst at", ["dX (identity)", "E"]),
    ("dense_sse", ("return 0.5 * float(", "return float("), "E", "constant factor 2", ["dE/dYhat"]),
    ("dense_sse", ("np.sum(mask[..., None] * (Yhat - V) ** 2)", "np.sum((Yhat - V) ** 2)"), "E",
     "sums the padded frames too", ["dE/dYhat"]),
    ("dense_sse", ("return mask[..., None] * (Yhat - V)", "return Yhat - V"), "dE/dYhat",
     "wrong only on padded frames", ["E"]),
    ("momentum", ("velocity = momentum * velocity - lr * grad", "velocity = momentum * velocity + lr * grad"),
     "Δw (step 2)", "the gradient is subtracted", ["inputs"]),
    ("momentum", ("velocity = momentum * velocity - lr * grad", "velocity = - lr * grad"), "w (step 2)",
     "plain SGD", ["inputs", "w (step 1)"]),
    ("momentum", ("return w + velocity, velocity", "w += velocity\n    return w, velocity"), "inputs",
     "changed its input arrays in place", []),
]


@pytest.mark.parametrize("exercise,edit,tensor,words,still_pass", WRONG, ids=[f"{w[0]}:{w[2]}:{i}" for i, w in enumerate(WRONG)])
def test_a_wrong_solution_fails_with_the_right_message(exercise, edit, tensor, words, still_pass):
    result = G.grade(_wrong(*edit), exercise)
    assert not result.passed and not result.problem, str(result)
    rows = _rows(result)
    assert not rows[tensor].passed, str(result)
    assert words in rows[tensor].message, str(result)
    assert f"FAIL {tensor}" in str(result)
    for name in still_pass:
        assert rows[name].passed, f"{name} should still pass:\n{result}"


def test_a_raising_or_misshapen_solution_is_reported():
    r = G.grade(_wrong("m = np.asarray(m, dtype=np.float64).reshape(-1, 1)", "m = 1 / 0"), "step_forward")
    assert r.problem == "lstm_step_forward raised ZeroDivisionError: division by zero"
    r = G.grade(_wrong("return y, h, c, cache", "return y, h, c"), "step_forward")
    assert r.problem == "lstm_step_forward must return a tuple of 4 values, it returned a tuple of 3"
    r = G.grade(_wrong("return y, h, c, cache", "return y[:, :2], h, c, cache"), "step_forward")
    assert _rows(r)["y"].message == "shape (3, 2), expected (3, 5)"


def test_compare_hints():
    want = np.arange(1.0, 9.0).reshape(8, 1)
    assert "all zeros" in G.compare("a", np.zeros_like(want), want).message
    swapped = want.copy()
    swapped[[0, 1, 2, 3]] = swapped[[2, 3, 0, 1]]           # H = 2: blocks i and f exchanged
    assert "gates i and f are swapped" in G.compare("a", swapped, want, gates=True).message
    assert G.compare("a", want * (1 + 1e-12), want).passed
    assert not G.compare("a", want * (1 + 1e-6), want).passed   # 1e-8 is the threshold
