"""talkinghead.demo.cli: the options of ``talkinghead demo`` reach :class:`talkinghead.demo.DemoSettings`."""

import pytest

from talkinghead.cli import main


def test_cli_demo_passes_the_recipe_options_to_demo_settings(monkeypatch, tmp_path):
    import talkinghead.demo.run as demo_run

    class Captured(Exception):
        pass

    def fake_demo(out_dir, settings, progress=True):
        raise Captured(settings)

    monkeypatch.setattr(demo_run, "demo", fake_demo)
    with pytest.raises(Captured) as got:
        main(["demo", "-o", str(tmp_path), "--quick", "--recipe", "paper", "--min-delta", "0.02",
              "--blstm-nodes", "total", "--shape-weight", "none"])
    s = got.value.args[0]
    t = s.train
    assert (t.recipe, t.min_delta, t.blstm_nodes, t.shape_weight, t.patience) == ("paper", 0.02, "total", "none", 3)
    assert (s.utterances, t.n_hidden, t.epochs) == (12, 16, 3)                # the rest as --quick has it
    kw = s.train_settings()
    assert kw.recipe == "paper" and kw.lr is None and kw.optimizer is None  # the recipe's own SGD, 1e-6
    with pytest.raises(Captured) as got:
        main(["demo", "-o", str(tmp_path), "--patience", "5", "--hidden", "32", "--seed", "4"])
    s = got.value.args[0]
    t = s.train
    assert (t.patience, t.n_hidden, t.recipe, s.train_settings().lr) == (5, 32, "fast", 2e-3)
    assert s.seed == t.seed == 4 and (t.epochs, t.aam_sample, t.n_texture) == (40, 1000, 0.95)   # DEMO_TRAIN
