"""talkinghead.experiments.abtest: the A/B kit of Section 5.4, from the key to a browser session.

The first tests need no corpus (key, statistics, response sheets).  A module fixture then makes a
corpus of five utterances of the built-in speaker (Festival audio when installed; split 2 train /
1 valid / 2 test), trains FBB-4 and FF-4 for 2 epochs on a 5-component AAM, and makes a kit of 2
trials with the CLI.  The last test drives that kit's index.html in headless Chromium (Debian's
chromium + chromium-driver through selenium); it skips, saying why, where there is no browser.
"""

import csv
import json
import math
import re
import time

import numpy as np
import pytest
from scipy.stats import beta

from talkinghead.cli import main
from talkinghead.errors import FileFormatError
from talkinghead.experiments import abtest
from talkinghead.experiments.abtest import (
    balanced_sides,
    make_key,
    preference_test,
    read_key,
    read_responses,
    score_kit,
    write_page,
)

# ----------------------------------------------------------------------------- key and statistics


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 10])
def test_balanced_sides_differ_by_at_most_one_and_are_shuffled(n):
    orders = set()
    extra = set()
    for seed in range(40):
        s = balanced_sides(n, np.random.default_rng(seed))
        assert len(s) == n and set(s) <= {"A", "B"}
        assert abs(s.count("A") - s.count("B")) == n % 2
        orders.add(tuple(s))
        if n % 2:
            extra.add(max(("A", "B"), key=s.count))
    if n >= 2:
        assert len(orders) > 1          # random order, not always ABAB...
    if n % 2:
        assert extra == {"A", "B"}      # the odd trial goes either way


def test_make_key_schema_seed_and_too_few_utterances():
    ids = [f"u{i}" for i in range(8)]
    key = make_key(["FBB-128", "HMM"], ids, 5, seed=3)
    assert key["systems"] == {"A": "FBB-128", "B": "HMM"}
    assert [t["trial"] for t in key["trials"]] == [1, 2, 3, 4, 5]
    assert all(set(t) == {"trial", "utterance", "left"} for t in key["trials"])
    utts = [t["utterance"] for t in key["trials"]]
    assert len(set(utts)) == 5 and set(utts) <= set(ids)
    assert make_key(["FBB-128", "HMM"], ids, 5, seed=3) == key
    assert any(make_key(["FBB-128", "HMM"], ids, 5, seed=s) != key for s in range(4, 8))
    with pytest.raises(ValueError, match="only 8"):
        make_key(["a", "b"], ids, 9)


def test_preference_test_is_the_exact_binomial_test_and_clopper_pearson():
    p, (lo, hi) = preference_test(7, 3)
    # P(X <= 3) + P(X >= 7) for X ~ Bin(10, 1/2) = 2 (1 + 10 + 45 + 120) / 1024
    assert p == pytest.approx(352 / 1024, abs=1e-12)
    # Clopper-Pearson: the beta quantiles of Clopper & Pearson (1934)
    assert lo == pytest.approx(beta.ppf(0.025, 7, 4), abs=1e-9)
    assert hi == pytest.approx(beta.ppf(0.975, 8, 3), abs=1e-9)
    p0, ci0 = preference_test(0, 6)
    assert p0 == pytest.approx(2 / 64) and ci0[0] == 0.0
    assert preference_test(0, 0) == (None, None)


def _write_kit(tmp_path, trials=((1, "A"), (2, "B"), (3, "A"), (4, "B"))):
    kit = tmp_path / "kit"
    kit.mkdir()
    key = {"systems": {"A": "FBB-128", "B": "HMM"},
           "trials": [{"trial": t, "utterance": f"arctic_a000{t}", "left": s} for t, s in trials]}
    (kit / "key.json").write_text(json.dumps(key))
    return kit


def _sheet(path, rows, header="listener,trial,choice"):
    path.write_text("\n".join([header] + [",".join(map(str, r)) for r in rows]) + "\n", encoding="utf-8")
    return path


def test_score_maps_answers_through_the_key(tmp_path, capsys):
    kit = _write_kit(tmp_path)                     # left: 1 A, 2 B, 3 A, 4 B
    s1 = _sheet(tmp_path / "ann.csv", [("ann", 1, "left"), ("ann", 2, "right"), ("ann", 3, "left"),
                                        ("ann", 4, "neutral")])               # A A A neutral, left 2/3
    s2 = _sheet(tmp_path / "bob.csv", [('"bob, jr"', 1, "right"), ('"bob, jr"', 2, "right"),
                                        ('"bob, jr"', 4, "LEFT")])            # B A B, left 1/3, misses 3
    assert main(["abtest", "score", str(kit), str(s1), str(s2)]) == 0
    out = capsys.readouterr().out
    r = json.loads((kit / "score.json").read_text())
    assert r["counts"] == {"A": 4, "neutral": 1, "B": 2} and r["n"] == 7 and r["n_decisive"] == 6
    assert (r["A"], r["neutral"], r["B"]) == pytest.approx((400 / 7, 100 / 7, 200 / 7))
    p, ci = preference_test(4, 2)
    assert r["p_value"] == pytest.approx(p) and r["ci95"] == pytest.approx(ci)
    ann, bob = r["listeners"]["ann"], r["listeners"]["bob, jr"]
    assert (ann["A"], ann["neutral"], ann["B"], ann["left"], ann["right"]) == (3, 1, 0, 2, 1)
    assert ann["left_rate"] == pytest.approx(2 / 3) and ann["missing_trials"] == []
    assert (bob["A"], bob["B"], bob["left_rate"], bob["missing_trials"]) == (1, 2, pytest.approx(1 / 3), [3])
    assert r["left_rate"] == pytest.approx(3 / 6)
    assert r["systems"] == {"A": "FBB-128", "B": "HMM"}
    assert "A = FBB-128 57.1 %, neutral 14.3 %, B = HMM 28.6 %" in out
    assert "4 of 6 prefer A" in out and re.search(r"bob, jr\s+1\s+0\s+2\s+0\.33\s+3", out)


@pytest.mark.parametrize("rows, header, line, message", [
    ([("ann", 1, "left")], "listener,trial,answer", 1, "expected the header listener,trial,choice"),
    ([("ann", 1, "left"), ("ann", 9, "left")], None, 3, "unknown trial 9"),
    ([("ann", 1, "better")], None, 2, "bad choice 'better'"),
    ([("ann", "one", "left")], None, 2, "trial 'one' is not a number"),
    ([("ann", 1)], None, 2, "expected 3 fields"),
    ([("", 1, "left")], None, 2, "empty listener"),
    ([("ann", 1, "left"), ("ann", 1, "right")], None, 3, "answers trial 1 a second time"),
])
def test_bad_response_sheets_name_file_and_line(tmp_path, capsys, rows, header, line, message):
    kit = _write_kit(tmp_path)
    sheet = _sheet(tmp_path / "r.csv", rows, header or "listener,trial,choice")
    with pytest.raises(FileFormatError, match=re.escape(message)) as info:
        score_kit(kit, [sheet])
    assert info.value.path == str(sheet) and info.value.line == line
    assert main(["abtest", "score", str(kit), str(sheet)]) == 2
    assert f"{sheet}:{line}: " in capsys.readouterr().err
    assert not (kit / "score.json").exists()


def test_empty_sheets_and_bad_keys(tmp_path):
    kit = _write_kit(tmp_path)
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(FileFormatError, match="empty file"):
        read_responses(tmp_path / "empty.csv", [1])
    with pytest.raises(FileFormatError, match="no answers"):
        score_kit(kit, [_sheet(tmp_path / "h.csv", [])])
    # the same answer in two sheets is one listener answering twice
    a, b = _sheet(tmp_path / "a.csv", [("ann", 2, "left")]), _sheet(tmp_path / "b.csv", [("ann", 2, "left")])
    with pytest.raises(FileFormatError, match=re.escape(f"(first at {a}:2)")):
        score_kit(kit, [a, b])
    with pytest.raises(FileFormatError, match="no key.json"):
        read_key(tmp_path)
    for bad, msg in [({"systems": {"A": "x"}, "trials": []}, '"systems"'),
                     ({"systems": {"A": "x", "B": "y"}, "trials": [{"trial": 1, "utterance": "u", "left": "C"}]},
                      "trials[0]"),
                     ({"systems": {"A": "x", "B": "y"}, "trials": [{"trial": 1, "utterance": "u", "left": "A"},
                                                                   {"trial": 1, "utterance": "v", "left": "B"}]},
                      "appears twice")]:
        (kit / "key.json").write_text(json.dumps(bad))
        with pytest.raises(FileFormatError, match=re.escape(msg)):
            read_key(kit)
    (kit / "key.json").write_text("{not json")
    with pytest.raises(FileFormatError, match="not valid JSON"):
        read_key(kit)


def _kit_with_id(tmp_path, kit_id="k1"):
    kit = _write_kit(tmp_path)
    key = json.loads((kit / "key.json").read_text())
    (kit / "key.json").write_text(json.dumps(dict(key, kit=kit_id)))
    return kit


def test_a_sheet_of_another_kit_is_refused_naming_both_ids(tmp_path, capsys):
    kit = _kit_with_id(tmp_path, "k1")
    other = _sheet(tmp_path / "o.csv", [("ann", 1, "left", "k2")], "listener,trial,choice,kit")
    assert main(["abtest", "score", str(kit), str(other)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and f"{other}:2: " in err and "'k2', not to this kit 'k1'" in err
    assert not (kit / "score.json").exists()
    mine = _sheet(tmp_path / "m.csv", [("ann", 1, "left", "k1"), ("ann", 2, "left", "k1")], "listener,trial,choice,kit")
    assert score_kit(kit, [mine])["counts"] == {"A": 1, "neutral": 0, "B": 1}


def test_an_old_sheet_without_the_kit_column_is_scored_with_a_warning(tmp_path, caplog):
    kit = _kit_with_id(tmp_path, "k1")
    with caplog.at_level("WARNING"):
        r = score_kit(kit, [_sheet(tmp_path / "a.csv", [("ann", 1, "left")])])
    assert r["counts"]["A"] == 1 and "no kit column" in caplog.text


@pytest.mark.parametrize("encoding, bom", [("utf-8", b""), ("utf-8", b"\xef\xbb\xbf"), ("utf-16", b""),
                                           ("utf-16-le", b""), ("utf-16-be", b""), ("cp1252", b""),
                                           ("latin-1", b"")])
def test_sheets_in_spreadsheet_encodings_are_read(tmp_path, encoding, bom):
    kit = _kit_with_id(tmp_path, "k1")
    text = "listener,trial,choice,kit\r\nJosé Müller – “J”,1,left,k1\r\nJosé Müller – “J”,2,neutral,k1\r\n"
    if encoding == "latin-1":
        text = text.replace("–", "-").replace("“", '"').replace("”", '"').replace('"J"', "J")
    sheet = tmp_path / "r.csv"
    sheet.write_bytes(bom + text.encode(encoding))
    r = score_kit(kit, [sheet])
    name = next(iter(r["listeners"]))
    assert name.startswith("José Müller") and r["counts"] == {"A": 1, "neutral": 1, "B": 0}


def test_make_overwrite_keeps_response_sheets_and_score_by_moving_the_old_kit_aside(tmp_path, caplog):
    kit = _kit_with_id(tmp_path, "old1")
    (kit / "videos").mkdir()
    (kit / "index.html").write_text("page")
    (kit / "responses-ann.csv").write_text("listener,trial,choice\nann,1,left\n")
    (kit / "score.json").write_text("{}")
    with caplog.at_level("WARNING"):
        abtest._replace_kit(kit)
    aside = tmp_path / "kit.replaced-old1"
    assert not kit.exists() and (aside / "responses-ann.csv").exists() and (aside / "score.json").exists()
    assert "responses-ann.csv, score.json" in caplog.text and str(aside) in caplog.text
    # a kit of nothing but its own files is simply replaced
    (tmp_path / "x").mkdir()
    kit2 = _kit_with_id(tmp_path / "x", "k2")
    (kit2 / "videos").mkdir()
    abtest._replace_kit(kit2)
    assert not kit2.exists() and not list((tmp_path / "x").glob("*.replaced-*"))


def test_the_page_writes_the_kit_id_into_every_answer(tmp_path):
    key = dict(make_key(["A1", "B1"], ["u1", "u2"], 2, seed=0), kit="abc123")
    write_page(tmp_path / "index.html", key)
    page = (tmp_path / "index.html").read_text()
    assert '<script id="kit" type="application/json">"abc123"</script>' in page
    assert '"listener,trial,choice,kit"' in page


def test_page_holds_the_videos_but_not_the_key(tmp_path):
    key = make_key(["FBB-128", "HMM-secret"], ["u1", "u2", "u3"], 3, seed=0)
    write_page(tmp_path / "index.html", key)
    page = (tmp_path / "index.html").read_text()
    trials = json.loads(re.search(r'<script id="trials" type="application/json">(.*?)</script>', page, re.S)[1])
    assert trials == [{"trial": t, "left": f"videos/trial-0{t}-left.mp4", "right": f"videos/trial-0{t}-right.mp4"}
                      for t in (1, 2, 3)]
    assert "HMM-secret" not in page and "FBB-128" not in page and "u1" not in page
    # offline: no URL of any server, no request of its own (fetch / XHR / import), nothing external
    assert not re.search(r"https?://|//[a-z0-9.-]+\.[a-z]{2,}/", page)
    assert not re.search(r"fetch\(|XMLHttpRequest|import\(|<link|src=\"http", page)
    assert "default-src 'none'" in page


# ----------------------------------------------------------------------------- a real kit

TRIALS = 2


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A five-utterance corpus (2 test utterances) and two 2-epoch runs, FBB-4 and FF-4, on one AAM."""
    from talkinghead.corpus.build import synthesize_corpus
    from talkinghead.labels import festival_available
    from talkinghead.system import open_corpus, train

    root = tmp_path_factory.mktemp("abtest")
    synthesize_corpus(root / "corpus", n_utterances=5, seed=3, use_festival=festival_available(), jobs=2,
                      progress=False)
    open_corpus(root / "corpus").resplit(0, (0.4, 0.2, 0.4))
    small = {"n_shape": 4, "n_texture": 6, "n_appearance": 5}
    a = train(root / "corpus", root / "fbb", topology="FBB", n_hidden=4, epochs=2, aam_sample=300, progress=False,
              **small)
    train(root / "corpus", root / "ff", topology="FF", n_hidden=4, epochs=2, aam=a.aam_path, progress=False)
    return root


@pytest.fixture(scope="module")
def kit(runs):
    out = runs / "kit"
    assert main(["abtest", "make", str(runs / "fbb"), str(runs / "ff"), "--corpus", str(runs / "corpus"),
                 "--n", str(TRIALS), "--seed", "5", "-o", str(out)]) == 0
    return out


def test_make_writes_page_videos_and_balanced_key(runs, kit):
    from talkinghead.system import open_corpus
    from talkinghead.video import media_duration, read_audio

    c = open_corpus(runs / "corpus")
    key = read_key(kit)
    assert key["systems"] == {"A": "FBB-4", "B": "FF-4"}
    assert sorted(t["utterance"] for t in key["trials"]) == c.manifest["split"]["test"]
    assert sorted(t["left"] for t in key["trials"]) == ["A", "B"]
    assert sorted(p.name for p in (kit / "videos").iterdir()) == [
        f"trial-0{t}-{s}.mp4" for t in (1, 2) for s in ("left", "right")]
    for t in key["trials"]:
        u = c[t["utterance"]]
        for side in ("left", "right"):
            video = kit / "videos" / f"trial-0{t['trial']}-{side}.mp4"
            n, _ = media_duration(video)
            assert n == u.n_frames
            if u.audio is not None:          # the utterance's own recording, as long as the video
                wave, sr = read_audio(video)
                assert abs(len(wave) / sr - n / c.fps) < 0.1
    kit_json = json.loads((kit / "kit.json").read_text())
    assert kit_json["seed"] == 5 and kit_json["split"] == "test" and kit_json["n"] == TRIALS
    assert "FBB-4" not in (kit / "index.html").read_text()


def test_each_video_is_the_system_the_key_puts_on_its_side(runs, tmp_path, monkeypatch):
    """With V̂ made distinguishable (A: the mean face, B: +3 sd on the first appearance mode), the
    video on each side must be the rendering of the system the key names."""
    import talkinghead.system as system
    from talkinghead.video import read_frames

    model_a, aam = system.load_run(runs / "fbb")
    shift = np.zeros(aam.n_appearance_)
    shift[0] = 3 * math.sqrt(aam.appearance_variances_[0])

    def fake_predict(model, Ls):
        is_a = model.meta["pipeline"]["name"] == "FBB-4"
        return [np.zeros((len(L), aam.n_appearance_)) + (0 if is_a else shift) for L in Ls]

    monkeypatch.setattr(system, "predict", fake_predict)
    key = abtest.make_kit(runs / "fbb", runs / "ff", runs / "corpus", tmp_path / "kit", n=TRIALS, seed=1)
    c = system.open_corpus(runs / "corpus")
    for t in key["trials"]:
        u = c[t["utterance"]]
        ref = tmp_path / f"ref{t['trial']}.mp4"
        system.render_comparison(aam, u, {"A": np.zeros((u.n_frames, aam.n_appearance_))}, ref, fps=c.fps,
                                 recorded=False, captions=False)
        want = read_frames(ref).astype(float)
        diff = {side: np.abs(read_frames(tmp_path / "kit" / abtest.trial_video(t["trial"], side)) - want).mean()
                for side in ("left", "right")}
        a_side = "left" if t["left"] == "A" else "right"
        b_side = "right" if a_side == "left" else "left"
        assert diff[a_side] < 0.1 * diff[b_side], (t, diff)


def test_make_refuses_bad_requests_and_leaves_nothing_when_interrupted(runs, kit, tmp_path, monkeypatch, capsys):
    import talkinghead.system as system

    args = ["abtest", "make", str(runs / "fbb"), str(runs / "ff"), "--corpus", str(runs / "corpus")]
    assert main(args + ["--n", "3", "-o", str(tmp_path / "k")]) == 2
    assert "the test split has 2 utterance(s), fewer than the 3 trials" in capsys.readouterr().err
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    assert main(args + ["--n", "1", "-o", str(tmp_path / "other")]) == 2
    assert "holds no A/B kit" in capsys.readouterr().err and (tmp_path / "other" / "notes.txt").exists()
    assert main(args + ["--n", "1", "-o", str(kit)]) == 2
    assert "--overwrite" in capsys.readouterr().err and len(read_key(kit)["trials"]) == TRIALS
    with pytest.raises(SystemExit):                        # argparse: a count >= 1
        main(args + ["--n", "0", "-o", str(tmp_path / "k")])
    assert "must be >= 1, got 0" in capsys.readouterr().err

    calls = []

    def interrupted(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    real = system.render_comparison
    monkeypatch.setattr(system, "render_comparison", interrupted)
    with pytest.raises(KeyboardInterrupt):
        abtest.make_kit(runs / "fbb", runs / "ff", runs / "corpus", tmp_path / "half", n=1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other"]     # no kit, no temporary directory


# ----------------------------------------------------------------------------- in a browser

def _video_rect_std(driver, element) -> float:
    """Standard deviation of the screenshot's pixels inside ``element`` (0 for a blank video)."""
    import cv2

    png = np.frombuffer(driver.get_screenshot_as_png(), np.uint8)
    shot = cv2.imdecode(png, cv2.IMREAD_COLOR)
    r = driver.execute_script("const r = arguments[0].getBoundingClientRect(); "
                              "return [r.left, r.top, r.width, r.height, window.devicePixelRatio];", element)
    x, y, w, h = (int(v * r[4]) for v in r[:4])
    return float(shot[y:y + h, x:x + w].std())


def test_browser_plays_answers_saves_and_scores(runs, kit, tmp_path, chromium):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    from talkinghead.system import open_corpus

    downloads = tmp_path / "downloads"
    downloads.mkdir()
    d = chromium(downloads=downloads)
    c = open_corpus(runs / "corpus")
    key = read_key(kit)
    # the listener prefers A in trial 1 and has no preference in trial 2
    answers = {1: "left" if key["trials"][0]["left"] == "A" else "right", 2: "neutral"}
    try:
        d.get((kit / "index.html").as_uri())
        # the page's Content-Security-Policy refuses any request to a server
        blocked = d.execute_async_script(
            "const done = arguments[0]; document.addEventListener('securitypolicyviolation', "
            "e => done(e.effectiveDirective + ' ' + e.blockedURI)); new Image().src = 'http://127.0.0.1:9/x.png';"
            "setTimeout(() => done('not blocked'), 5000);")
        assert blocked == "img-src http://127.0.0.1:9/x.png"
        assert not d.find_element(By.ID, "start").is_enabled()           # a listener name first
        d.find_element(By.ID, "listener").send_keys("listener 1")
        d.find_element(By.ID, "start").click()
        for t in key["trials"]:
            assert d.find_element(By.ID, "progress").text == f"Trial {t['trial']} of {TRIALS}"
            for side in ("left", "right"):
                assert not d.find_element(By.ID, "choose-neutral").is_enabled()   # not before both played
                video = d.find_element(By.ID, f"video-{side}")
                d.execute_script("arguments[0].playbackRate = 4;", video)        # the test's only shortcut
                d.find_element(By.ID, f"play-{side}").click()
                WebDriverWait(d, 60).until(lambda _: d.find_element(By.ID, f"status-{side}").text == "played")
                width, frames, audio_bytes = d.execute_script(
                    "const v = arguments[0]; return [v.videoWidth, v.getVideoPlaybackQuality().totalVideoFrames, "
                    "v.webkitAudioDecodedByteCount];", video)
                assert width == c.frame_size[0]
                assert frames >= c[t["utterance"]].n_frames - 2, "the video did not decode in Chromium"
                if c[t["utterance"]].audio is not None:
                    assert audio_bytes > 0
                assert _video_rect_std(d, video) > 10, "the video shows no picture"
            if t["trial"] == 1:
                d.save_screenshot(str(tmp_path / "trial1.png"))
            d.find_element(By.ID, f"choose-{answers[t['trial']]}").click()
        save = d.find_element(By.ID, "save")
        WebDriverWait(d, 10).until(lambda _: save.is_displayed())
        save.click()
        sheet = downloads / "responses-listener_1.csv"
        deadline = time.monotonic() + 20
        while not sheet.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        requested, blocked_ids = {}, set()     # DevTools Network events: what was asked for, what CSP stopped
        for e in d.get_log("performance"):
            m = json.loads(e["message"])["message"]
            if m["method"] == "Network.requestWillBeSent":
                requested[m["params"]["requestId"]] = m["params"]["request"]["url"]
            elif m["method"] == "Network.loadingFailed" and m["params"].get("blockedReason") == "csp":
                blocked_ids.add(m["params"]["requestId"])
    finally:
        d.quit()
    assert sheet.exists(), f"no download in {downloads}: {list(downloads.iterdir())}"
    with open(sheet, newline="") as fh:
        assert list(csv.reader(fh)) == [["listener", "trial", "choice", "kit"],
                                        ["listener 1", "1", answers[1], key["kit"]],
                                        ["listener 1", "2", "neutral", key["kit"]]]
    # offline: the page asked for nothing but itself and its videos
    assert [requested[i] for i in blocked_ids] == ["http://127.0.0.1:9/x.png"]
    loaded = {u for i, u in requested.items() if i not in blocked_ids}
    assert not [u for u in loaded if re.match(r"(https?|wss?|ftp):", u)]
    mine = {u for u in loaded if u.startswith("file:")}
    assert mine == {(kit / "index.html").as_uri()} | {(kit / abtest.trial_video(t, s)).as_uri()
                                                      for t in (1, 2) for s in ("left", "right")}
    assert (tmp_path / "trial1.png").stat().st_size > 10_000

    assert main(["abtest", "score", str(kit), str(sheet)]) == 0
    r = json.loads((kit / "score.json").read_text())
    assert (r["A"], r["neutral"], r["B"], r["n"]) == (50.0, 50.0, 0.0, 2)
    assert r["p_value"] == pytest.approx(1.0) and r["ci95"] == pytest.approx(list(preference_test(1, 0)[1]))
    assert r["listeners"]["listener 1"]["left_rate"] == (1.0 if answers[1] == "left" else 0.0)


def test_a_second_scorer_of_one_kit_is_told_it_is_in_use(tmp_path, capsys):
    import os
    import subprocess
    import sys

    kit = _write_kit(tmp_path)
    sheet = _sheet(tmp_path / "ann.csv", [("ann", 1, "left")])
    holder = ("import sys, time\nfrom talkinghead.outputs import directory_lock\n"
              "with directory_lock(sys.argv[1], 'A/B kit', beside=True):\n"
              "    print('held', flush=True)\n    time.sleep(60)\n")   # a scorer (or make) in the middle of writing
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen([sys.executable, "-c", holder, str(kit)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout.readline().strip() == "held"
        assert main(["abtest", "score", str(kit), str(sheet)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.splitlines() == [err] and f"in use by PID {proc.pid}" in err and "A/B kit" in err
        assert not (kit / "score.json").exists()
    finally:
        proc.kill()
        proc.wait()
    assert main(["abtest", "score", str(kit), str(sheet)]) == 0   # the holder gone, scoring works
    assert json.loads((kit / "score.json").read_text())["counts"]["A"] == 1
