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


GRID_ALIGN = Path(__file__).resolve().parents[1] / "data" / "faces" / "grid" / "id2_vcd_swwp2s.align"


def test_labels_takes_time_scale_and_word_alignments_and_never_gives_a_one_frame_stub(capsys):
    """Issue 13.8: GRID's .align is in 1/25 ms and times words."""
    assert main(["labels", str(GRID_ALIGN)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--time-scale" in err and "400" in err
    assert main(["labels", str(GRID_ALIGN), "--time-scale", "400"]) == 2  # words: the hint names the CLI options
    err = capsys.readouterr().err
    assert "--word-alignments" in err and "--map 'set=PHONE'" in err and "mapping={" not in err
    assert main(["labels", str(GRID_ALIGN), "--time-scale", "400", "--word-alignments"]) == 0
    out = capsys.readouterr().out
    assert "frames:    75 at 25 fps" in out and "words:     6: set white with p two soon" in out


@pytest.mark.parametrize("name", sorted(p.name for p in DATA.iterdir()
                                        if p.suffix in (".lab", ".TextGrid", ".segs", ".pho", ".xlab")))
def test_every_real_alignment_passes_the_time_unit_check(name):
    from talkinghead.labels.alignment import check_time_unit

    tier = "michael" if name == "mfa_michaelandsickmichael_short.TextGrid" else None  # two speakers' tiers
    check_time_unit(read_alignment(DATA / name, tier=tier))  # real speech is never refused


def test_reader_hints_name_cli_options(tmp_path, capsys):
    """Issue 13.11: --tier and --encoding, not tier= / encoding=."""
    assert main(["labels", str(DATA / "mfa_michaelandsickmichael_short.TextGrid")]) == 2
    err = capsys.readouterr().err
    assert "no phone tier" in err and "--tier NAME" in err and "pass tier=" not in err
    (tmp_path / "l.lab").write_bytes("0 100000 sil\n100000 900000 caf\xe9\n".encode("latin-1"))
    assert main(["labels", str(tmp_path / "l.lab")]) == 2
    err = capsys.readouterr().err
    assert "--encoding" in err and "pass encoding=" not in err


def test_an_alignment_longer_than_an_hour_is_one_line_before_any_allocation(tmp_path, capsys):
    lab = tmp_path / "huge.lab"
    lab.write_text("0 1000000000000000 sil\n")   # 1e8 s: 2.5e9 frames, ~24 GB of labels
    assert main(["labels", str(lab), "--npy", str(tmp_path / "L.npy")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and f"{lab}:1: the alignment lasts 1e+08 s" in err
    assert "maximum of 3600 s" in err and "--max-seconds allows more" in err and "--hidden" not in err
    lab.write_text("0 40000000000 sil\n")        # 4000 s: allowed when asked for
    assert main(["labels", str(lab), "--max-seconds", "5000"]) == 0
    assert main(["labels", str(lab)]) == 2 and "maximum of 3600 s" in capsys.readouterr().err
