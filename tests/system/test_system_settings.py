"""talkinghead.system.settings: one TrainSettings, from which the command lines of train, demo and
sweep, run.json and the sweep's jobs follow."""

import argparse
import dataclasses

import pytest

from talkinghead.cli import build_parser
from talkinghead.system.settings import TrainSettings, option


def _sub(name):
    parser = build_parser()
    return [a for a in parser._actions if a.dest == "command"][0].choices[name]


def _options(parser) -> dict:
    return {a.dest: a for a in parser._actions if a.option_strings}


def test_every_field_is_one_option_of_train_with_its_metadata():
    opts = _options(_sub("train"))
    for f in dataclasses.fields(TrainSettings):
        a = opts[f.name]
        assert a.option_strings == [f.metadata["flag"]] and a.default == f.default and a.help == f.metadata["help"]
        assert a.choices == f.metadata["choices"] and a.type is f.metadata["type"]
    assert set(opts) - set(TrainSettings.field_names()) == {"help", "output", "aam", "overwrite", "no_resume",
                                                            "no_progress"}


def test_parsed_options_are_the_settings():
    args = _sub("train").parse_args(["c", "-o", "r", "--topology", "FB", "--hidden", "6", "--recipe", "paper",
                                     "--clip-norm", "5", "--n-shape", "0.9", "--shape-weight", "none"])
    s = TrainSettings.from_args(args)
    assert s == TrainSettings(topology="FB", n_hidden=6, recipe="paper", clip_norm=5.0, n_shape=0.9,
                              shape_weight="none")
    assert s.aam_params == {"n_shape": 0.9, "n_texture": 100, "n_appearance": 87, "shape_weight": "none"}
    with pytest.raises(SystemExit):
        _sub("train").parse_args(["c", "-o", "r", "--blstm-nodes", "both"])


def test_the_sweep_takes_every_field_but_its_grid_and_the_demo_its_shared_few():
    from talkinghead.demo.cli import SHARED
    from talkinghead.experiments.sweep import GRID_FIELDS, NOT_IN_SWEEP

    sweep = _options(_sub("sweep"))
    assert {n for n in TrainSettings.field_names() if n in sweep} == \
        set(TrainSettings.field_names()) - set(GRID_FIELDS) - set(NOT_IN_SWEEP)
    demo = _options(_sub("demo"))
    assert {n for n in TrainSettings.field_names() if n in demo} == set(SHARED) | {"seed"}
    # the demo's own defaults are shown, and an option not given is not set
    assert "(default 128; --quick: 16)" in demo["n_hidden"].help and demo["n_hidden"].default is argparse.SUPPRESS
    args = _sub("demo").parse_args(["--hidden", "8"])
    assert args.n_hidden == 8 and not hasattr(args, "epochs")


def test_run_json_round_trip_and_fields_an_older_file_lacks():
    s = TrainSettings(topology="BB", n_hidden=12, lr=3e-8, optimizer="sgd", n_texture=None, shape_weight=2.0)
    assert TrainSettings.from_dict(s.to_dict()) == s
    older = {k: v for k, v in s.to_dict().items() if k != "clip_norm"}      # written before clip_norm existed
    assert TrainSettings.from_dict(older).clip_norm is None
    with pytest.raises(TypeError, match="unknown training setting.*'chunks'.*known"):
        TrainSettings.from_dict({**s.to_dict(), "chunks": 4})


def test_a_run_json_without_its_train_entry_is_read_from_what_it_recorded():
    info = {"settings": {"topology": "FBB", "n_hidden": 16, "batch_size": 8, "patience": 3, "seed": 1,
                         "optimizer": {"kind": "MomentumSGD", "clip_norm": None, "lr": 1e-7, "momentum": 0.5},
                         "recipe": "paper", "min_delta": 0.01, "blstm_nodes": "total"}, "epochs": 30}
    spec = {"sample": 300, "params": {"n_shape": 0.99, "n_texture": 10, "n_appearance": 0.98}}
    s = TrainSettings.from_run(info, spec)
    assert s == TrainSettings(topology="FBB", n_hidden=16, batch_size=8, patience=3, seed=1, optimizer=None,
                              lr=1e-7, momentum=0.5, recipe="paper", min_delta=0.01, blstm_nodes="total",
                              epochs=30, aam_sample=300, n_shape=0.99, n_texture=10, n_appearance=0.98)
    # Adam under the paper recipe is an explicit override
    info["settings"]["optimizer"] = {"kind": "Adam", "clip_norm": None, "lr": 1e-3}
    assert TrainSettings.from_run(info, spec).optimizer == "adam"


def test_run_key_is_what_decides_the_weights_by_itself():
    key = TrainSettings().run_key()
    assert set(key) == {"topology", "n_hidden", "blstm_nodes", "chunk", "lookahead", "input", "recipe", "batch_size",
                        "patience", "min_delta", "stop_on", "seed"}


def test_a_new_field_reaches_the_parser_and_the_run_key_from_its_declaration_alone():
    """What the dataclass docstring promises for a field added by a later change."""
    from dataclasses import dataclass, field

    @dataclass(frozen=True)
    class More(TrainSettings):
        warmup: int = field(default=0, metadata=option("--warmup", "epochs at a lower rate first (default 0)",
                                                       type=int))

    p = argparse.ArgumentParser()
    More.add_arguments(p)
    assert More.from_args(p.parse_args(["--warmup", "2"])).warmup == 2
    assert More().run_key()["warmup"] == 0 and More.from_dict(TrainSettings().to_dict()).warmup == 0


def test_audio_options_reach_the_feature_settings():
    p = argparse.ArgumentParser()
    TrainSettings.add_arguments(p)
    s = TrainSettings.from_args(p.parse_args(["--input", "audio", "--audio-order", "0", "--audio-norm", "utterance"]))
    st = s.audio_feature_settings
    assert (st.order, st.normalise, st.dim) == (0, "utterance", 13)
    assert TrainSettings(input="audio").audio_feature_settings.dim == 39          # the default: + Δ + ΔΔ
    assert TrainSettings().audio_feature_settings is None                          # labels read no audio
    with pytest.raises(SystemExit):
        p.parse_args(["--audio-order", "3"])
