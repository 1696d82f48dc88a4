"""talkinghead.system.features: the AAM of a run is rebuilt only when an input that decides it changes."""

import json
import shutil

from quick_demo import QUICK

from talkinghead.system import load_run


def test_aam_is_reused_when_the_deciding_inputs_match_and_rebuilt_when_one_changes(demo_dir, tmp_path, caplog):
    """Issue 13.3: aam.json records timings and component counts beside the inputs; only the
    inputs (corpus, training frames, sample, parameters, seed) decide whether to rebuild."""
    import logging

    from talkinghead.corpus.features import aam_fingerprint
    from talkinghead.system import build_or_load_aam

    shutil.copy(demo_dir / "run" / "aam.npz", tmp_path / "aam.npz")
    shutil.copy(demo_dir / "run" / "aam.json", tmp_path / "aam.json")
    recorded = json.loads((tmp_path / "aam.json").read_text())
    assert "seconds" in recorded and "n_appearance" in recorded  # recorded, but not compared
    stamp = (tmp_path / "aam.npz").stat().st_mtime_ns
    s = QUICK.train
    with caplog.at_level(logging.INFO, logger="talkinghead.system"):
        aam = build_or_load_aam(demo_dir / "corpus", tmp_path / "aam.npz", s.aam_sample, s.aam_params, s.seed)
    assert "reusing the AAM" in caplog.text and (tmp_path / "aam.npz").stat().st_mtime_ns == stamp
    assert aam_fingerprint(aam) == aam_fingerprint(load_run(demo_dir / "run")[1])
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="talkinghead.system"):
        build_or_load_aam(demo_dir / "corpus", tmp_path / "aam.npz", s.aam_sample, s.aam_params, s.seed + 1)
    assert "other settings: rebuilding" in caplog.text
    assert json.loads((tmp_path / "aam.json").read_text())["seed"] == s.seed + 1
