"""The teaching notebooks of examples/notebooks/ run from top to bottom, and their own ``assert``
cells hold (a failing assert is a cell error).  They are stored without outputs, so that what a
user opens is what CI ran and a diff shows code, not base64 plots; the docs site
(``docs/conf.py``) executes them again as pages.

Needs the ``test`` extra (nbclient, ipykernel, matplotlib).
"""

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
]
NOTEBOOKS = sorted(p.name for p in NB_DIR.glob("*.ipynb"))


def _read(name):
    return nbformat.read(NB_DIR / name, as_version=4)


def test_the_five_notebooks_are_there():
    assert [n for n in EXPECTED if n not in NOTEBOOKS] == []


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_is_stored_clean_and_checks_itself(name):
    nb = _read(name)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    dirty = [i for i, c in enumerate(nb.cells) if c.cell_type == "code" and (c.outputs or c.execution_count)]
    assert dirty == [], f"{name}: cells {dirty} carry outputs; clear them before committing"
    assert nb.metadata.get("kernelspec", {}).get("name") == "python3"
    asserting = [c for c in code if "\nassert " in "\n" + c.source]
    assert len(asserting) >= 3, f"{name}: only {len(asserting)} cells with assert statements"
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


def test_notebook_2_without_torch_says_so_and_passes(tmp_path, monkeypatch):
    """Without torch, notebook 2 prints one line about it, skips the comparison and still passes."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.setenv(var, "1")
    nb = _read("02_deep_blstm.ipynb")
    # `import torch` raises ImportError once sys.modules["torch"] is None
    nb.cells.insert(0, nbformat.v4.new_code_cell("import sys\nsys.modules['torch'] = None"))
    NotebookClient(nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    printed = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "torch is not installed: the comparison with torch.nn.LSTM is skipped" in printed
    assert "BLSTM vs torch.nn.LSTM" not in printed
