"""``talkinghead corpus synth / ingest / info`` end to end."""

import json
import shutil

import pytest

from talkinghead.cli import main


def test_synth_and_info(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["corpus", "synth", "-o", str(out), "--utterances", "2", "--no-festival", "--jobs", "1",
                 "--seed", "3"]) == 0
    assert "wrote 2 utterances" in capsys.readouterr().out
    assert main(["corpus", "info", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["utterances"] == 2 and d["split_seed"] == 3 and d["with_audio"] == 0
    # a second run into the same directory is refused, with a readable one-line error
    assert main(["corpus", "synth", "-o", str(out), "--utterances", "1", "--no-festival"]) == 2
    assert "not empty" in capsys.readouterr().err


def test_ingest_cli(grid_dir, tmp_path, capsys):
    al = tmp_path / "al"
    al.mkdir()
    shutil.copy(grid_dir / "id2_vcd_swwp2s.align", al)
    out = tmp_path / "g"
    args = ["corpus", "ingest", str(grid_dir / "id2_vcd_swwp2s.mpg"), "-o", str(out), "--alignments", str(al),
            "--landmarks", str(grid_dir), "--time-scale", "400"]
    assert main(args) == 2  # words, not phones: refused with the option that helps
    assert "--word-alignments" in capsys.readouterr().err and not (out / "corpus.json").exists()
    assert main(args + ["--word-alignments"]) == 0
    err = capsys.readouterr().err   # one clip: no test utterance, said aloud
    assert f"warning: the test split of {out} is empty (1 utterances, fractions 0.8/0.1/0.1)" in err
    assert main(["corpus", "info", str(out), "--check", "full"]) == 0
    assert "1 utterances, 75 frames" in capsys.readouterr().out
    # the GRID path no longer dead-ends: the corpus trains
    assert main(["train", str(out), "-o", str(tmp_path / "run"), "--epochs", "1", "--hidden", "2",
                 "--aam-sample", "30", "--n-shape", "3", "--n-texture", "3", "--n-appearance", "3"]) == 0
    assert (tmp_path / "run" / "model.npz").exists()


def test_info_on_a_non_corpus(tmp_path, capsys):
    assert main(["corpus", "info", str(tmp_path)]) == 2
    assert "no corpus.json" in capsys.readouterr().err


def test_ingest_cut_cli(grid_dir, tmp_path):
    """One 'long recording' with one alignment file per sentence (absolute times, GRID units)."""
    lines = (grid_dir / "id2_vcd_swwp2s.align").read_text().split("\n")
    words = [ln for ln in lines if ln.strip() and not ln.endswith("sil")]
    al = tmp_path / "sentences"
    al.mkdir()
    (al / "first.align").write_text("\n".join(words[:3]) + "\n")
    (al / "second.align").write_text("\n".join(words[3:]) + "\n")
    out = tmp_path / "cut"
    rc = main(["corpus", "ingest", str(grid_dir / "id2_vcd_swwp2s.mpg"), "-o", str(out), "--alignments", str(al),
               "--landmarks", str(grid_dir), "--time-scale", "400", "--cut", "--word-alignments"])
    assert rc == 0
    from talkinghead.corpus import Corpus

    c = Corpus.open(out, validate="full")
    assert sorted(u.id for u in c) == ["first", "second"]
    assert sum(u.n_frames for u in c) <= 75


def test_resplit_takes_fractions_and_warns_of_an_empty_test_split(tiny_corpus, tmp_path, capsys):
    import json

    c = tmp_path / "c"
    shutil.copytree(tiny_corpus, c, ignore=shutil.ignore_patterns("cache"))
    assert main(["corpus", "resplit", str(c), "--seed", "1"]) == 0
    captured = capsys.readouterr()
    assert "test 0" in captured.out and "warning: the test split" in captured.err and "--fractions" in captured.err
    assert main(["corpus", "resplit", str(c), "--seed", "1", "--fractions", "0.34,0.33,0.33"]) == 0
    captured = capsys.readouterr()
    assert "train 1, valid 1, test 1" in captured.out and "warning" not in captured.err
    assert json.loads((c / "corpus.json").read_text())["split"]["fractions"] == [0.34, 0.33, 0.33]
    with pytest.raises(SystemExit):
        main(["corpus", "resplit", str(c), "--seed", "1", "--fractions", "0.5,0.5,0.5"])
    assert "summing to 1" in capsys.readouterr().err


def test_an_unfinished_corpus_says_rerun_to_resume(tmp_path, capsys):
    (tmp_path / "c" / ".build").mkdir(parents=True)
    (tmp_path / "c" / ".build" / "options.json").write_text("{}")
    assert main(["corpus", "info", str(tmp_path / "c")]) == 2
    assert "unfinished corpus" in capsys.readouterr().err
