"""talkinghead.pipeline and talkinghead.pipeline_cli: the deprecated names of the old modules
resolve to their new homes (talkinghead.system, talkinghead.demo), each with a DeprecationWarning."""

import argparse
import importlib

import pytest

import talkinghead.pipeline as pipeline
import talkinghead.pipeline_cli as pipeline_cli


@pytest.mark.parametrize("name", sorted(pipeline.MOVED))
def test_every_old_name_resolves_to_its_new_home_with_a_deprecation_warning(name):
    module, new = pipeline.MOVED[name]
    with pytest.warns(DeprecationWarning, match=rf"talkinghead\.pipeline\.{name} is deprecated: use {module}\.{new}"):
        got = getattr(pipeline, name)
    assert got is getattr(importlib.import_module(module), new)


def test_from_import_warns_and_an_unknown_name_is_an_attribute_error():
    with pytest.warns(DeprecationWarning, match="talkinghead.system.training.train"):
        from talkinghead.pipeline import train
    from talkinghead.system import train as new_train

    assert train is new_train
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        pipeline.nope  # noqa: B018


def test_old_cli_register_adds_the_four_subcommands_with_a_warning():
    sub = argparse.ArgumentParser().add_subparsers()
    with pytest.warns(DeprecationWarning, match="talkinghead.system.cli.register and talkinghead.demo.cli.register"):
        pipeline_cli.register(sub)
    assert {"train", "synthesize", "evaluate", "demo"} <= set(sub.choices)
    with pytest.warns(DeprecationWarning, match="talkinghead.system.cli.OTHER_READINGS"):
        from talkinghead.pipeline_cli import OTHER_READINGS
    assert "pooled_appearance_rmse" in OTHER_READINGS
