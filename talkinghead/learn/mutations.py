"""Planted bugs: one-line edits of a module's source (mutation testing), run as a copy.

The gradient-check walkthrough (``examples/gradcheck_walkthrough.py``) and notebook 01 plant
two bugs in :mod:`talkinghead.nn.reference` this way to show a gradient check catching them;
:mod:`talkinghead.learn.hunt` draws one of :data:`REFERENCE_MUTATIONS` for the student to find,
and the tests plant wrong solutions in the exercise file to check the grader's messages.

A :class:`Mutation` replaces one exact, unique piece of text (``good``) by ``bad``; the line it
lands on is the answer of the bug hunt.
"""

from __future__ import annotations

import inspect
import sys
from dataclasses import dataclass

__all__ = ["Mutation", "REFERENCE_MUTATIONS", "plant", "mutated_line", "module_from_source", "reference_source"]


@dataclass(frozen=True)
class Mutation:
    """A one-line bug: ``good`` (text that occurs exactly once in the source) becomes ``bad``.
    ``function``: where it is; ``label``: the equation of ``docs/nn.md`` it breaks; ``what``: the
    bug in words (shown once the hunt is over)."""

    name: str
    function: str
    label: str
    good: str
    bad: str
    what: str


def plant(source: str, mutation: Mutation) -> str:
    """``source`` with the mutation applied.  The text to replace must occur exactly once
    (otherwise the reference changed and the catalogue must follow: ValueError)."""
    n = source.count(mutation.good)
    if n != 1:
        raise ValueError(f"mutation {mutation.name}: {mutation.good!r} occurs {n} times in the source, not once")
    return source.replace(mutation.good, mutation.bad)


def mutated_line(source: str, mutation: Mutation) -> int:
    """The 1-based line of the planted copy of ``source`` that the mutation edits."""
    return source[: source.index(mutation.good)].count("\n") + 1


def module_from_source(source: str, name: str, filename: str = "<planted>"):
    """Execute ``source`` as a new module called ``name`` (not registered in sys.modules)."""
    module = type(sys)(name)
    module.__file__ = filename
    exec(compile(source, filename, "exec"), module.__dict__)
    return module


def reference_source() -> str:
    """The source text of :mod:`talkinghead.nn.reference`."""
    from talkinghead.nn import reference

    return inspect.getsource(reference)


#: The bugs the hunt plants in a copy of ``talkinghead/nn/reference.py``.  Each is caught by the
#: hunt's report (``tests/learn/test_learn_hunt.py`` checks every one).
REFERENCE_MUTATIONS = [
    Mutation("forget_path", "lstm_step_backward", "B8", "dc_prev = (1 - m) * dc + dc_new * f + ",
             "dc_prev = (1 - m) * dc + ",
             "the path of δc through the forget gate into c_{t-1} (δc̃_t ⊙ f_t) is dropped"),
    Mutation("gate_swap", "lstm_step_backward", "B5-B7", "[dz_i, dz_f, dz_g, dz_o]", "[dz_f, dz_i, dz_g, dz_o]",
             "the errors of gates i and f are swapped when δz is assembled"),
    Mutation("mask_carried_dh", "lstm_step_backward", "B1", "dh_new = m * (dy + dh)", "dh_new = m * dy + dh",
             "the mask multiplies only δy: a padded step lets the carried δh into its gates"),
    Mutation("output_gate_tanh", "lstm_step_backward", "B3", "dz_o = dh_new * tc * do_dz",
             "dz_o = dh_new * c_new * do_dz", "δz_o uses c̃_t instead of tanh(c̃_t)"),
    Mutation("tanh_prime_cell", "lstm_step_backward", "B4", "dh_new * o * (1 - tc ** 2)", "dh_new * o * (1 - tc)",
             "tanh'(c̃) written 1 − tanh c̃ instead of 1 − tanh² c̃"),
    Mutation("input_gate_operand", "lstm_step_backward", "B5", "dz_i = dc_new * g * di_dz",
             "dz_i = dc_new * i * di_dz", "δz_i multiplies by i_t instead of g_t"),
    Mutation("forget_gate_operand", "lstm_step_backward", "B6", "dz_f = dc_new * c_prev * df_dz",
             "dz_f = dc_new * c_new * df_dz", "δz_f multiplies by c̃_t instead of c_{t-1}"),
    Mutation("tanh_prime_g", "lstm_step_backward", "B2", "1 - g ** 2, o * (1 - o)", "1 - g, o * (1 - o)",
             "tanh'(z_g) written 1 − g instead of 1 − g²"),
    Mutation("padded_dh", "lstm_step_backward", "B9", "dh_prev = (1 - m) * dh + dz @ W_hh", "dh_prev = dz @ W_hh",
             "δh is not passed on around a padded step (the (1 − m) δh_t term of B9)"),
    Mutation("bias_mean", "lstm_step_backward", "G3", "db = dz.sum(axis=0)", "db = dz.mean(axis=0)",
             "the bias gradient averages over the batch instead of summing"),
    Mutation("peephole_o", "lstm_step_backward", "B4", "+ m * dc + w_co * dz_o", "+ m * dc",
             "the output gate's peephole path w_co ⊙ δz_o into δc̃_t is dropped"),
    Mutation("padded_c", "lstm_step_forward", "L7", "c = m * c_new + (1 - m) * c_prev",
             "c = m * c_new + (1 - m) * h_prev", "a padded step carries h_{t-1} into the cell instead of c_{t-1}"),
    Mutation("no_input_gate", "lstm_step_forward", "L4", "c_new = f * c_prev + i * g", "c_new = f * c_prev + g",
             "the cell adds g_t without the input gate"),
    Mutation("bptt_order", "lstm_backward", "BPTT", "for t, step in reversed(steps):", "for t, step in steps:",
             "BPTT visits the steps in the forward pass's order instead of backwards"),
    Mutation("reverse_runs_forward", "lstm_forward", "BLSTM", "(range(T - 1, -1, -1) if reverse else range(T))",
             "(range(T) if reverse else range(T))",
             "the reverse direction runs forwards in time (gradients stay consistent: only outputs show it)"),
    Mutation("dense_no_fprime", "dense_backward", "Eq. 15", "dX = delta @ W", "dX = np.asarray(dY) @ W",
             "the input error skips f'(a): Wᵀ ∂E/∂y instead of Wᵀ δ"),
    Mutation("dense_bias_mean", "dense_backward", "Eq. 14", "db = delta.reshape(-1, H).sum(axis=0)",
             "db = delta.reshape(-1, H).mean(axis=0)", "the output bias gradient averages over frames"),
    Mutation("sse_grad_mask", "sse_grad", "Eq. 13", "return m * (Yhat - Y)", "return (Yhat - Y)",
             "the error signal is not masked: padded frames send errors"),
    Mutation("sse_half", "sse", "Eq. 10", "return 0.5 * float(", "return float(",
             "the ½ of Eq. 10 is missing (so E's gradient is twice Eq. 13's)"),
]
