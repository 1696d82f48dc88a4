"""What the tests of tests/system and tests/demo share: the size of the quick demo run that the
session fixture ``demo_dir`` (tests/conftest.py) makes, and the sentence they speak."""

from talkinghead.demo import DemoSettings
from talkinghead.video import video_info

#: The settings of ``demo_dir``: ``talkinghead demo --quick --utterances 8 --epochs 2 --hidden 8``.
QUICK = DemoSettings.quick(utterances=8, epochs=2, n_hidden=8)
#: ARCTIC words only, so the Festival-free fallback (mean durations) can time it too.
TEXT = "Author of the danger trail."
#: The command line of ``demo_dir`` (its output directory appended after ``-o``).
ARGS = ["--quick", "--utterances", "8", "--epochs", "2", "--hidden", "8", "--no-progress", "--jobs", "2",
        "--text", TEXT]


def frames(path):
    """``(n_frames, width, height)`` of a video file."""
    info = video_info(path)
    return info.n_frames, info.width, info.height
