import re

from talkinghead.cli import main
from talkinghead.render.bench import DEFAULT_CLIP

import pytest


def test_bench_render_runs_and_prints_fps(capsys):
    if not DEFAULT_CLIP.exists():
        pytest.skip("GRID fixture missing")
    assert main(["bench", "render", "--frames", "6", "--peer-frames", "2", "--upscale", "1", "--no-encode"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^\d+ fps$", out.strip().splitlines()[-1])
    assert "reconstruct" in out and "composite" in out and "ours (aam.warp.warp_map_xy" in out and "warp + composite" in out
