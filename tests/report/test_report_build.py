"""The report of a real (tiny) run: demo writes it, ``talkinghead report`` writes it, content is right.

The session fixture ``demo_dir`` (tests/report/conftest.py) is ``talkinghead demo --quick`` with 8
utterances, FBB-8 and 2 epochs, without Festival.
"""

import json
import re
import shutil

import numpy as np
import pytest

from talkinghead.cli import main
from talkinghead.errors import AAMError, RenderError
from talkinghead.system import features, label_settings_from_meta, load_run, open_corpus
from talkinghead.report import content, write_report
from talkinghead.report.build import make_page, pick_utterance

from test_report_page import SECTIONS, Tags, check_offline, decode_data_uri


def _figures(text):
    return [decode_data_uri(u)[1] for u in Tags(text).attrs("img", "src")]


def test_demo_writes_a_report_with_every_section(demo_dir):
    summary = json.loads((demo_dir / "demo.json").read_text())
    assert summary["report"] == "report.html"
    text = (demo_dir / "report.html").read_text(encoding="utf-8")
    p = check_offline(text)
    assert [a.get("id") for t, a in p.tags if t == "section"] == list(SECTIONS)
    body = " ".join(p.text)
    rows = json.loads((demo_dir / "metrics.json").read_text())
    for name, r in rows.items():                                    # our rows, as the evaluation wrote them
        assert name in body
        for m in ("shape_rmse", "texture_rmse", "appearance_rmse"):
            assert f"{r[m]:.3f}" in body
    assert "FBB-128 (paper)" in body and "156.502" in body and "HMM (paper)" in body and "167.540" in body
    # 2 curves (loss, validation RMSE), 3 appearance dimensions + the lip opening, the key frames
    figs = _figures(text)
    assert len(figs) == 2 + 4 + 1
    assert all(f.shape[0] > 100 and f.shape[1] > 300 and f.std() > 10 for f in figs)
    strip = figs[-1]
    assert strip.shape[0] > 4 * 150                                # four rows of key frames
    # the video beside the page is linked and has a poster still
    beside = ["demo.mp4", *(["tts.mp4"] if summary["tts_video"] else [])]      # tts.mp4 when Festival is there
    assert p.attrs("video", "src") == beside and "demo.mp4" in p.attrs("a", "href")
    assert summary["demo_video"]["utterance"] in body
    if summary.get("hmm"):                                          # the demo's HMM baseline is one more system
        hmm = summary["hmm"]["name"]
        assert f"<td>{hmm}</td>" in text and f"system {hmm}" in body
        table = text[text.index('<table class="metrics">'):]
        assert table.index(f"<td>{summary['training']['name']}</td>") < table.index(f"<td>{hmm}</td>")


def test_lip_opening_of_the_aam_follows_the_landmarks(demo_dir):
    model, aam = load_run(demo_dir / "run")
    c = open_corpus(demo_dir / "corpus")
    u = pick_utterance(c, "test")
    _, _, (V,) = features(c, aam, [u], label_settings_from_meta(model.meta, c.phone_set))
    rec = content.landmark_lip_opening(aam, u.load_landmarks())
    fit = content.inner_lip_opening(aam, V)
    assert fit.shape == rec.shape == (u.n_frames,)
    assert rec.max() > 5 and rec.min() < 1                            # the mouth opens and closes
    assert np.corrcoef(fit, rec)[0, 1] > 0.95                         # Eq. 7 shapes follow the recording
    # the mean appearance is the mean shape's opening: the mean gap of the three inner-lip pairs
    pos = dict(zip(content.LIP_POINTS, content.lip_positions(aam)))
    mean = aam.reconstruct_shape(np.zeros(aam.n_shape_))
    gaps = [np.linalg.norm(mean[pos[u]] - mean[pos[lo]]) for u, lo in ((61, 67), (62, 66), (63, 65))]
    assert content.inner_lip_opening(aam, np.zeros((1, aam.n_appearance_)))[0] == pytest.approx(np.mean(gaps))


def test_content_helpers_check_their_input(demo_dir):
    _, aam = load_run(demo_dir / "run")
    k = content.key_frame_indices(100, 4)
    assert list(k) == sorted(set(k)) and len(k) == 4 and k[0] >= 10 and k[-1] <= 90
    assert list(content.key_frame_indices(2, 4)) == [0, 1]
    with pytest.raises(RenderError):
        content.key_frame_indices(0)
    with pytest.raises(RenderError, match="shape"):
        content.trajectory_plots(np.zeros((5, 3)), {"net": np.zeros((4, 3))}, 25.0)
    hist = [{"epoch": 1, "train_loss": 2.0, "val_loss": None, "val_rmse": None, "best": True}]
    (only,) = content.history_plots(hist)                            # no validation split: the training loss
    assert [s.label for s in only.series] == ["training"] and list(only.vlines) == [1.0]
    aam.model_indices_ = np.array([i for i in aam.model_indices_ if i != 66])
    with pytest.raises(AAMError, match="66"):
        content.lip_positions(aam)


def test_cli_report_on_a_run_with_opencv_plots(demo_dir, tmp_path, capsys):
    out = tmp_path / "sub" / "r.html"
    assert main(["report", str(demo_dir / "run"), "--corpus", str(demo_dir / "corpus"), "-o", str(out),
                 "--backend", "opencv", "--dims", "1", "--key-frames", "2", "--no-progress"]) == 0
    assert str(out) in capsys.readouterr().out
    text = out.read_text(encoding="utf-8")
    p = check_offline(text)
    body = " ".join(p.text)
    assert "plots drawn by opencv" in body
    assert "phone-state mean" in body and "global mean" in body       # evaluated now: network + baselines
    assert len(_figures(text)) == 2 + 2 + 1
    assert "no videos beside this report" in body                     # nothing beside r.html
    # --video links a file, relative to the page
    assert main(["report", str(demo_dir / "run"), "-o", str(out), "--metrics", str(demo_dir / "metrics.json"),
                 "--video", str(demo_dir / "demo.mp4"), "--no-progress", "--key-frames", "1"]) == 0
    p = Tags(out.read_text(encoding="utf-8"))
    assert p.attrs("video", "src") == [f"../../{demo_dir.name}/demo.mp4"]
    assert (out.parent / p.attrs("video", "src")[0]).resolve() == (demo_dir / "demo.mp4").resolve()


def test_cli_report_default_is_beside_the_run(demo_dir, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(demo_dir / "run", run)
    assert main(["report", str(run), "--corpus", str(demo_dir / "corpus"), "--metrics",
                 str(demo_dir / "metrics.json"), "--no-progress", "--key-frames", "1"]) == 0
    assert (run / "report.html").is_file()


@pytest.mark.parametrize("extra,message", [
    (["--utterance", "nope"], "no utterance 'nope'"),
    (["-o", "report.txt"], "ending in .html"),
    (["--metrics", "BAD"], "not JSON"),
    (["--metrics", "LIST"], "expected {system"),
    (["--metrics", "TEXT"], "metric 'shape_rmse' is 'low', not a number"),
    (["--video", "missing.mp4"], "no such video"),
])
def test_cli_report_bad_input_is_one_line_and_leaves_the_old_page(demo_dir, tmp_path, capsys, extra, message,
                                                                   monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "BAD").write_text("{not json")
    (tmp_path / "LIST").write_text("[1, 2]")
    (tmp_path / "TEXT").write_text('{"BLSTM": {"shape_rmse": "low"}}')
    out = tmp_path / "report.html"
    out.write_text("old page")
    args = ["report", str(demo_dir / "run"), "--corpus", str(demo_dir / "corpus"), "-o", str(out),
            "--metrics", str(demo_dir / "metrics.json"), "--no-progress"] + extra
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert out.read_text() == "old page"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["BAD", "LIST", "TEXT", "report.html"]  # no temporary file


@pytest.mark.parametrize("history, message", [
    ([{"epoch": 1, "val_rmse": "n/a"}], "record 0 (epoch 1): 'val_rmse' is 'n/a', not a number"),
    ([{"epoch": 1, "train_loss": [1, 2]}], "'train_loss' is [1, 2], not a number"),
    ({"epoch": 1}, "expected a list of per-epoch records"),
])
def test_cli_report_with_a_non_numeric_history_is_one_line(demo_dir, tmp_path, capsys, history, message):
    import json

    run = tmp_path / "run"
    shutil.copytree(demo_dir / "run", run)
    (run / "train" / "history.json").write_text(json.dumps(history))
    assert main(["report", str(run), "--corpus", str(demo_dir / "corpus"), "--metrics",
                 str(demo_dir / "metrics.json"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and message in err and "history.json" in err


def test_cli_report_usage_errors(demo_dir, capsys):
    for bad in (["--dims", "0"], ["--key-frames", "50"], ["--backend", "gnuplot"]):
        with pytest.raises(SystemExit) as e:
            main(["report", str(demo_dir / "run")] + bad)
        assert e.value.code == 2
    assert "usage" in capsys.readouterr().err


def test_write_report_api_matches_the_cli(demo_dir, tmp_path):
    page = make_page(demo_dir / "run", demo_dir / "corpus", metrics=demo_dir / "metrics.json",
                     videos=None, page_dir=demo_dir, backend="opencv", dims=2, n_key_frames=1)
    beside = ["demo.mp4", *(["tts.mp4"] if (demo_dir / "tts.mp4").exists() else [])]
    assert [v.path for v in page.videos] == beside                     # found beside the page
    assert len(page.trajectories) == 3 and page.key_frames.image.shape[0] > 150
    path = write_report(tmp_path / "x.html", demo_dir / "run", demo_dir / "corpus",
                        metrics=json.loads((demo_dir / "metrics.json").read_text()), backend="opencv",
                        n_key_frames=1)
    assert path.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")


def test_tts_video_beside_the_page_is_linked_too(demo_dir, tmp_path):
    for name in ("demo.mp4", "tts.mp4"):
        shutil.copy(demo_dir / "demo.mp4", tmp_path / name)
    page = make_page(demo_dir / "run", demo_dir / "corpus", metrics=demo_dir / "metrics.json", videos=None,
                     page_dir=tmp_path, backend="opencv", dims=1, n_key_frames=1)
    assert [v.path for v in page.videos] == ["demo.mp4", "tts.mp4"]
    assert all(v.poster is not None and v.poster.shape[1] > 100 for v in page.videos)
    assert "Festival" in page.videos[1].caption


# ----------------------------------------------------------------------------- in a browser

def test_report_in_chromium_loads_only_itself_and_its_video(demo_dir, tmp_path, chromium):
    """The page in headless Chromium: every picture decodes, the video's metadata loads, and the
    page asks for nothing but itself and demo.mp4 (DevTools network log)."""
    from selenium.webdriver.support.ui import WebDriverWait

    d = chromium(window="1200,3000")
    try:
        d.get((demo_dir / "report.html").as_uri())
        WebDriverWait(d, 30).until(lambda _: d.execute_script(
            "return [...document.images].every(i => i.complete) && "
            "[...document.querySelectorAll('video')].every(v => v.readyState >= 1);"))
        sizes = d.execute_script("return [...document.images].map(i => [i.naturalWidth, i.naturalHeight]);")
        duration = d.execute_script("return document.querySelector('video').duration;")
        sections = d.execute_script("return [...document.querySelectorAll('section')].map("
                                    "s => [s.id, s.getBoundingClientRect().height]);")
        d.save_screenshot(str(tmp_path / "report.png"))
        urls = [json.loads(e["message"])["message"]["params"]["request"]["url"] for e in d.get_log("performance")
                if json.loads(e["message"])["message"]["method"] == "Network.requestWillBeSent"]
    finally:
        d.quit()
    assert len(sizes) == 7 and all(w > 100 and h > 100 for w, h in sizes)
    assert duration > 1.0
    assert [s for s, _ in sections] == list(SECTIONS) and all(h > 50 for _, h in sections)
    files = {u for u in urls if u.startswith("file:")}
    videos = ["demo.mp4", *(["tts.mp4"] if (demo_dir / "tts.mp4").exists() else [])]   # tts.mp4: with Festival
    assert files == {(demo_dir / "report.html").as_uri(), *((demo_dir / v).as_uri() for v in videos)}
    assert not [u for u in urls if re.match(r"(https?|wss?|ftp):", u)]    # (chrome:// is the browser's own tab)


def test_further_runs_on_the_same_aam_are_more_systems(demo_dir, tmp_path):
    from talkinghead.system import train

    other = train(demo_dir / "corpus", tmp_path / "ff", topology="FF", n_hidden=4, epochs=1, aam=demo_dir / "run" / "aam.npz",
                  progress=False)
    out = tmp_path / "both.html"
    assert main(["report", str(demo_dir / "run"), str(other.out_dir), "--corpus", str(demo_dir / "corpus"),
                 "-o", str(out), "--key-frames", "1", "--dims", "1", "--no-progress", "--backend", "opencv"]) == 0
    text = out.read_text(encoding="utf-8")
    body = " ".join(Tags(text).text)
    assert "FF-4" in body and "FBB-8" in body and "phone-state mean" in body
    assert text.index("<td>FBB-8</td>") < text.index("<td>FF-4</td>") < text.index("<td>phone-state mean</td>")
    strip = _figures(text)[-1]
    assert strip.shape[1] > 5 * 120                                     # recorded | resynthesis | FBB | FF | mean
    # a run on another AAM is refused, naming both
    solo = train(demo_dir / "corpus", tmp_path / "solo", topology="F", n_hidden=2, epochs=1, aam_sample=60,
                 n_shape=2, n_texture=2, n_appearance=2, progress=False)
    with pytest.raises(AAMError, match="another AAM"):
        make_page(demo_dir / "run", demo_dir / "corpus", metrics=demo_dir / "metrics.json",
                  others=[solo.out_dir], backend="opencv", n_key_frames=1)
