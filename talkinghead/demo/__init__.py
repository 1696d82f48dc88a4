"""``talkinghead demo``: the whole system on the built-in synthetic speaker (:mod:`talkinghead.demo.run`),
with its subcommand in :mod:`talkinghead.demo.cli`.  The top floor below the command line."""

from talkinghead.demo.run import DEMO_TEXT, DemoSettings, demo

__all__ = ["DEMO_TEXT", "DemoSettings", "demo"]
