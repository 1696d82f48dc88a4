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


def test_bench_render_end_to_end_line_per_preset(capsys):
    if not DEFAULT_CLIP.exists():
        pytest.skip("GRID fixture missing")
    assert main(["bench", "render", "--frames", "4", "--peer-frames", "1", "--upscale", "1",
                 "--presets", "ultrafast,medium"]) == 0
    out = capsys.readouterr().out
    for preset in ("ultrafast", "medium"):
        assert re.search(rf"end to end .* -> \d+ fps \(render \+ encode overlapped, preset {preset}\)", out)
        assert re.search(rf"encoding .* preset {preset}; PSNR \d+\.\d dB", out)


def test_bench_render_refuses_an_unknown_preset():
    from talkinghead.errors import VideoError

    if not DEFAULT_CLIP.exists():
        pytest.skip("GRID fixture missing")
    with pytest.raises(VideoError, match="unknown x264 preset 'turbo'"):
        from talkinghead.render.bench import _encode_and_end_to_end

        _encode_and_end_to_end(None, [], 0.0, ["turbo"])
