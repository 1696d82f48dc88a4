"""``talkinghead labels FILE``."""

from pathlib import Path

import numpy as np
import pytest

from talkinghead.cli import main
from talkinghead.labels import encode, frame_count, read_alignment

DATA = Path(__file__).resolve().parents[1] / "data" / "labels"


def test_labels_command_prints_summary_and_writes_npy(tmp_path, capsys):
    src = DATA / "slt_arctic_a0009_state_align_full.lab"
    out = tmp_path / "L.npy"
    assert main(["labels", str(src), "--fps", "25", "--npy", str(out)]) == 0
    text = capsys.readouterr().out
    al = read_alignment(src)
    n = frame_count(al, 25)
    assert f"frames:    {n} at 25 fps" in text and "40 phones (state-level)" in text
    assert "warning:" in text and "'eh' at 1.710 s" in text  # phones shorter than a frame
    L = np.load(out)
    np.testing.assert_array_equal(L, encode(al, n, warn=False))


def test_labels_command_options(tmp_path, capsys):
    src = DATA / "jtgt_arctic_a0001.TextGrid"
    assert main(["labels", str(src), "--frames", "130", "--format", "textgrid", "--keep-short-phones"]) == 0
    text = capsys.readouterr().out
    assert "frames:    130" in text and "padded" in text and "warning:" not in text


def test_labels_command_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.lab"
    bad.write_text("0 100 sil\n50 200 a\n")
    assert main(["labels", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:2" in err and "overlapping" in err
    assert main(["labels", str(DATA / "mfa_michaelandsickmichael_short.TextGrid")]) == 2
    assert "no phone tier" in capsys.readouterr().err
    unk = tmp_path / "unk.lab"
    unk.write_text("0 100000 sil\n100000 200000 qq\n")
    assert main(["labels", str(unk), "--frames", "1"]) == 2
    assert "'qq'" in capsys.readouterr().err
    assert main(["labels", str(unk), "--frames", "1", "--map", "qq=k"]) == 0


def test_bad_map_item_is_a_usage_error(tmp_path, capsys):
    lab = tmp_path / "a.lab"
    lab.write_text("0 1000000 sil\n1000000 3000000 aa\n")
    with pytest.raises(SystemExit) as exc:
        main(["labels", str(lab), "--map", "qq"])
    assert exc.value.code == 2 and "expected SYM=PHONE, got 'qq'" in capsys.readouterr().err
