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
    assert (s.recipe, s.min_delta, s.blstm_nodes, s.shape_weight, s.patience) == ("paper", 0.02, "total", "none", 3)
    kw = s.train_kwargs()
    assert kw["recipe"] == "paper" and kw["lr"] is None and kw["optimizer"] is None  # the recipe's own SGD, 1e-6
    with pytest.raises(Captured) as got:
        main(["demo", "-o", str(tmp_path), "--patience", "5"])
    s = got.value.args[0]
    assert s.patience == 5 and s.recipe == "fast" and s.train_kwargs()["lr"] == 2e-3
