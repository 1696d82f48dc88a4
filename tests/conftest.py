"""Fixtures shared across test areas."""

import shutil

import pytest

from talkinghead.cli import main


@pytest.fixture(scope="session")
def hmm_runs(tmp_path_factory):
    """A six-utterance corpus of the built-in speaker (no audio), an FB-4 network trained for one
    epoch on a small AAM (``net/``) and the HMM baseline trained ``--like`` it (``hmm/``, 3 ML
    passes, 2 MGE epochs).  Used by tests/hmm and tests/experiments."""
    from talkinghead.corpus.build import synthesize_corpus
    from talkinghead.system import TrainSettings, train

    root = tmp_path_factory.mktemp("hmmrun")
    synthesize_corpus(root / "corpus", n_utterances=6, seed=3, use_festival=False, jobs=1, progress=False)
    train(root / "corpus", root / "net", TrainSettings(topology="FB", n_hidden=4, epochs=1, aam_sample=200,
                                                       n_shape=0.95, n_texture=6, n_appearance=0.95), progress=False)
    assert main(["baseline", "train", str(root / "corpus"), "-o", str(root / "hmm"), "--like", str(root / "net"),
                 "--mge-epochs", "2", "--max-iter", "3"]) == 0
    return root


@pytest.fixture(scope="session")
def demo_dir(tmp_path_factory):
    """``talkinghead demo --quick`` with 8 utterances, an FBB-8 network and 2 epochs (corpus
    synthesis with Festival audio when installed, AAM, features, training, the HMM baseline,
    evaluation, rendering, report): tests/demo checks what it wrote, tests/system reuses its
    corpus and run directory (:mod:`quick_demo` has its sizes)."""
    import contextlib
    import io

    from quick_demo import ARGS

    out = tmp_path_factory.mktemp("demo")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["demo", "-o", str(out), *ARGS]) == 0
    (out / "stdout.txt").write_text(printed.getvalue(), encoding="utf-8")   # what it printed, for the guide's test
    return out


#: Headless Chromium as root, offline: no sandbox, no GPU, none of the browser's own network traffic.
CHROME_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync")


@pytest.fixture
def chromium(tmp_path):
    """A factory ``chromium(window="1100,800", downloads=None)`` of selenium drivers of headless
    Chromium (a fresh profile in ``tmp_path``, DevTools performance log on, downloads saved into
    ``downloads``), or a skip when selenium, Chromium or chromedriver is missing.  The caller quits
    the driver."""
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed (pip install -e .[test])")
    from selenium.webdriver.chrome.service import Service

    browser = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    driver = shutil.which("chromedriver")
    if not browser or not driver:
        pytest.skip("no Chromium and chromedriver on PATH (Debian: apt-get install chromium chromium-driver)")

    def make(window: str = "1100,800", downloads=None):
        opts = webdriver.ChromeOptions()
        opts.binary_location = browser
        for flag in CHROME_FLAGS:
            opts.add_argument(flag)
        opts.add_argument(f"--window-size={window}")
        opts.add_argument(f"--user-data-dir={tmp_path / 'profile'}")
        opts.set_capability("goog:loggingPrefs", {"performance": "ALL"})
        d = webdriver.Chrome(service=Service(driver), options=opts)
        if downloads is not None:
            d.execute_cdp_cmd("Browser.setDownloadBehavior", {"behavior": "allow", "downloadPath": str(downloads)})
        return d

    return make
