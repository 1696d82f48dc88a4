"""talkinghead.demo.run: ``talkinghead demo`` end to end on a tiny corpus of the built-in speaker
(the session fixture ``demo_dir``), and its refusal of text it cannot speak."""

import json
import math

import pytest
from quick_demo import frames

from talkinghead.cli import main
from talkinghead.labels import festival_available
from talkinghead.system import open_corpus
from talkinghead.video import read_audio


def test_demo_writes_corpus_run_metrics_and_videos(demo_dir, capsys):
    summary = json.loads((demo_dir / "demo.json").read_text())
    c = open_corpus(demo_dir / "corpus")
    assert len(c) == 8 and summary["corpus"]["frames"] == c.n_frames
    assert summary["training"]["n_epochs"] == 2 and summary["training"]["name"] == "FBB-8"
    hist = json.loads((demo_dir / "run" / "train" / "history.json").read_text())
    assert [h["epoch"] for h in hist] == [1, 2]
    # metrics: the network and both baselines, finite where defined
    rows = json.loads((demo_dir / "metrics.json").read_text())
    assert set(rows) == {"FBB-8", "HMM-tree+MGE", "phone-state mean", "global mean", "oracle", "oracle ±1 phone"}
    assert summary["hmm"]["name"] == "HMM-tree+MGE" and (demo_dir / "hmm" / "hmm.npz").exists()
    for name, r in rows.items():
        for m in ("shape_rmse", "texture_rmse", "appearance_rmse"):
            assert math.isfinite(r[m]) and r[m] > 0, (name, m)
    # Eq. 19 per frame gives every system a number; the per-dimension reading has none for a constant
    assert rows["global mean"]["correlation_per_dim"] is None
    for name in rows:
        assert -1 <= rows[name]["correlation"] <= 1
        assert rows[name]["pooled_appearance_rmse"] >= rows[name]["appearance_rmse"]
    # demo.mp4: one frame per frame of the held-out utterance, five panels side by side
    u = c[summary["demo_video"]["utterance"]]
    assert u.id in c.manifest["split"]["test"]
    n, w, h = frames(demo_dir / "demo.mp4")
    assert n == u.n_frames == summary["demo_video"]["n_frames"]
    assert w >= 5 * c.frame_size[0] and h > c.frame_size[1]
    assert summary["demo_video"]["panels"] == ["recorded", "AAM (true V)", "FBB-8", "HMM-tree+MGE", "phone-state mean"]
    if summary["festival"]:
        wave, sr = read_audio(demo_dir / "demo.mp4")
        assert abs(len(wave) / sr - n / c.fps) < 0.1
        tts = summary["tts_video"]
        n_tts, w_tts, _ = frames(demo_dir / "tts.mp4")
        assert n_tts == tts["n_frames"] > 10 and w_tts == c.frame_size[0]
    else:
        assert summary["tts_video"] is None


@pytest.mark.skipif(not festival_available(), reason="festival is not installed")
def test_demo_refuses_unspeakable_text_before_any_work(tmp_path, capsys, caplog):
    out = tmp_path / "d"
    assert main(["demo", "-o", str(out), "--quick", "--no-progress", "--text", "\u6f22\u5b57 \U0001F642"]) == 2
    err = capsys.readouterr().err
    assert "nothing to speak" in err and "left out '\u6f22' '\u5b57'" in caplog.text
    assert not (out / "corpus").exists() and not (out / "run").exists()
