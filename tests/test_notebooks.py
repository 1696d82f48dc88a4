"""The teaching notebooks of examples/notebooks/ run from top to bottom, their ``assert`` cells
hold (a failing assert is a cell error), and each of their key claims ran: every notebook states
them as named ``check(name, ok)`` calls, which print ``check passed: NAME``, and :data:`CHECKS`
lists the names each notebook must print.  They are stored without outputs, so that a diff shows
code, not base64 plots; the executed notebooks, with their outputs, are the pages of the docs site
(``docs/conf.py`` executes them at every build).

Needs the ``test`` extra (nbclient, ipykernel, matplotlib).
"""

import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
NB_DIR = ROOT / "examples" / "notebooks"
EXPECTED = [
    "01_lstm_cell_by_hand.ipynb",
    "02_deep_blstm.ipynb",
    "03_output_layer_and_loss.ipynb",
    "04_aam.ipynb",
    "05_fbb_on_the_builtin_speaker.ipynb",
    "06_vanishing_and_exploding_gradients.ipynb",
]
#: notebook -> the named checks that must have run (the claims of its text)
CHECKS = {
    "01_lstm_cell_by_hand.ipynb": [
        "step_by_hand_equals_the_reference", "fast_kernel_equals_the_reference_loop",
        "the_error_shrinks_at_every_step_back", "by_a_factor_above_the_smallest_forget_gate",
        "bptt_equals_central_differences_on_every_element", "the_eps_sweep_is_a_v",
        "the_fourth_order_stencil_does_better", "t8_catches_every_planted_bug", "t1_misses_the_forget_term_bug"],
    "02_deep_blstm.ipynb": [
        "padded_batch_equals_each_sequence_alone", "masked_reverse_scan_equals_each_sequence_alone",
        "naive_flips_are_right_only_on_the_unpadded_sequence", "forward_half_sees_the_past_and_reverse_half_the_future",
        "blstm_layer_equals_the_reference", "deep_network_equals_the_reference_stack", "fbb_gradient_check_passes"],
    "03_output_layer_and_loss.ipynb": [
        "padding_adds_half_b_squared_per_padded_frame", "eq13_equals_central_differences",
        "eqs14_15_equal_central_differences", "gradients_are_summed_not_averaged", "momentum_sgd_is_eq11",
        "momentum_steps_grow_to_alpha_over_one_minus_m", "momentum_and_adam_end_below_half_of_plain_sgd",
        "plain_sgd_at_the_momentum_step_diverges", "eight_sequences_are_memorised_not_learnt",
        "with_64_sequences_the_blstm_predicts_past_and_future", "the_lstm_learns_the_past_but_cannot_see_the_future"],
    "04_aam.ipynb": ["em_pca_finds_the_exact_subspace", "held_out_error_falls_with_every_component"],
    "05_fbb_on_the_builtin_speaker.ipynb": [
        "training_lowers_both_losses", "the_network_beats_the_global_mean", "the_mouth_opening_follows_the_truth"],
    "06_vanishing_and_exploding_gradients.ipynb": [
        "rnn_backward_equals_central_differences", "x0_gradient_grows_with_the_forget_bias",
        "vanilla_rnn_gradient_vanishes_below_the_lstms", "linear_rnn_factor_per_step_is_the_spectral_radius",
        "tanh_shrinks_below_the_spectral_radius", "lstm_factor_lies_between_the_mean_forget_gate_and_one",
        "clipping_keeps_the_direction_and_bounds_the_norm", "the_plain_step_explodes_the_loss",
        "the_clipped_step_lowers_the_loss", "chunks_carrying_the_state_give_the_whole_sequences_outputs",
        "chunks_carrying_the_error_give_full_bptt", "truncation_loses_more_the_longer_the_memory",
        "truncated_bptt_sends_nothing_past_the_chunk", "the_library_initialises_lstm_biases_at_zero",
        "a_forget_bias_of_one_passes_ten_times_more_error_ten_frames_back",
        "and_a_hundred_times_more_twenty_five_frames_back"],
}
PASSED = re.compile(r"^check passed: (\S+)$", re.M)
NOTEBOOKS = sorted(p.name for p in NB_DIR.glob("*.ipynb"))


def _read(name):
    return nbformat.read(NB_DIR / name, as_version=4)


def test_the_notebooks_are_there_and_each_has_its_checks():
    assert [n for n in EXPECTED if n not in NOTEBOOKS] == []
    assert sorted(CHECKS) == NOTEBOOKS


def _printed(nb) -> str:
    return "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs
                   if o.output_type == "stream")


def test_checks_are_read_from_the_outputs():
    out = "check passed: a\nother line check passed: b\ncheck passed: c\n"
    assert PASSED.findall(out) == ["a", "c"]


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_is_stored_clean_and_checks_itself(name):
    nb = _read(name)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    dirty = [i for i, c in enumerate(nb.cells) if c.cell_type == "code" and (c.outputs or c.execution_count)]
    assert dirty == [], f"{name}: cells {dirty} carry outputs; clear them before committing"
    assert nb.metadata.get("kernelspec", {}).get("name") == "python3"
    source = "\n".join(c.source for c in code)
    assert "def check(name, ok):" in source, f"{name} has no check() helper"
    missing = [k for k in CHECKS[name] if f'check("{k}"' not in source]
    assert missing == [], f"{name}: no check() call for {missing}"
    text = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    if any("matplotlib" in c.source for c in code):
        assert '".[plots]"' in text, f"{name} plots but does not say how to install matplotlib"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_executes(name, tmp_path, monkeypatch):
    # one BLAS thread in the kernel: on a shared 2-core machine OpenBLAS's spinning workers make
    # the small matrix products of these notebooks several times slower, not faster
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.setenv(var, "1")
    nb = _read(name)
    client = NotebookClient(nb, timeout=1800, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}})
    client.execute()          # raises CellExecutionError, with the cell and traceback, on any error
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert errors == []
    ran = PASSED.findall(_printed(nb))
    assert sorted(set(ran)) == sorted(ran), f"{name}: a check name printed twice"
    missing = [k for k in CHECKS[name] if k not in ran]
    assert missing == [], f"{name}: these checks did not run: {missing}"


def test_notebook_2_without_torch_says_so_and_passes(tmp_path, monkeypatch):
    """Without torch, notebook 2 prints one line about it, skips the comparison and still passes."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.setenv(var, "1")
    nb = _read("02_deep_blstm.ipynb")
    # `import torch` raises ImportError once sys.modules["torch"] is None
    nb.cells.insert(0, nbformat.v4.new_code_cell("import sys\nsys.modules['torch'] = None"))
    NotebookClient(nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    printed = _printed(nb)
    assert "torch is not installed: the comparison with torch.nn.LSTM is skipped" in printed
    assert "BLSTM vs torch.nn.LSTM" not in printed
