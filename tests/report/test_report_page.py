"""talkinghead.report.page: sections, inlined images that decode, escaping, no external URL."""

import base64
import html.parser
import re

import cv2
import numpy as np
import pytest

from talkinghead.errors import RenderError
from talkinghead.evaluate import PAPER_TABLE3
from talkinghead.report.page import Figure, ReportPage, Video, png_data_uri, relative_href, render_page

SECTIONS = ("metrics", "curves", "trajectories", "key-frames", "videos")
EVIL = "<script>alert('x')</script>&\"quote\""


class Tags(html.parser.HTMLParser):
    """Every start tag with its attributes, and the page's text."""

    def __init__(self, text):
        super().__init__(convert_charrefs=True)
        self.tags, self.text = [], []
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.text.append(data)

    def attrs(self, tag, name):
        return [a[name] for t, a in self.tags if t == tag and name in a]


def decode_data_uri(uri):
    m = re.fullmatch(r"data:image/(png|jpeg);base64,([A-Za-z0-9+/=]+)", uri)
    assert m, uri[:60]
    img = cv2.imdecode(np.frombuffer(base64.b64decode(m.group(2)), np.uint8), cv2.IMREAD_COLOR)
    assert img is not None and img.size > 0
    return m.group(1), img


def check_offline(text):
    """No attribute of the page names another origin, and nothing but data: URIs or relative paths."""
    p = Tags(text)
    for tag, attrs in p.tags:
        for name in ("src", "href", "poster", "action", "data"):
            v = attrs.get(name)
            if v is not None:
                assert not re.match(r"\s*([a-z][a-z0-9+.-]*:|//)", v, re.I) or v.startswith("data:image/"), (tag, v)
    assert not re.search(r"https?://", text)
    assert "url(" not in text and "@import" not in text
    assert "<script" not in text.lower()
    csp = [a["content"] for t, a in p.tags if t == "meta" and a.get("http-equiv") == "Content-Security-Policy"]
    assert csp and "default-src 'none'" in csp[0]
    return p


def _page(**kw):
    red = np.zeros((20, 30, 3), np.uint8)
    red[..., 0] = 255
    base = dict(title="report: FBB-8", facts=[("run", "/tmp/run")],
                metrics={"FBB-8": {"shape_rmse": 1.5, "texture_rmse": 5.0, "appearance_rmse": 400.0,
                                   "correlation": 0.61, "n_frames": 466, "n_utterances": 6},
                         "global mean": {"shape_rmse": 2.0, "texture_rmse": 7.0, "appearance_rmse": 600.0,
                                         "correlation": None, "n_frames": 466}},
                curves=[Figure(red, "loss")], trajectories=[Figure(red, "dim 1"), Figure(red, "lips")],
                key_frames=Figure(red, "key frames"), videos=[Video("demo.mp4", "side by side", red)])
    base.update(kw)
    return ReportPage(**base)


def test_page_has_every_section_the_paper_rows_and_images_that_decode():
    text = render_page(_page())
    p = check_offline(text)
    ids = [a.get("id") for t, a in p.tags if t == "section"]
    assert ids == list(SECTIONS)
    body = " ".join(p.text)
    for row in PAPER_TABLE3.values():                               # the paper's rows, all four numbers
        for v in row.values():
            assert f"{v:.3f}" in body
    assert "the paper (Table 3, its data)" in body and "not targets for this corpus" in body
    assert "1.500" in body and "0.610" in body and "\u2013" in body   # ours; an undefined correlation is a dash
    assert "<b>1.500</b>" in text                                    # the best of ours in bold
    imgs = p.attrs("img", "src")
    assert len(imgs) == 4
    for u in imgs:
        kind, img = decode_data_uri(u)
        assert kind == "png" and img.shape == (20, 30, 3) and (img[..., 2] == 255).all()   # BGR: red is channel 2
    (poster,) = p.attrs("video", "poster")
    assert decode_data_uri(poster)[0] == "jpeg"
    assert p.attrs("video", "src") == ["demo.mp4"] and "demo.mp4" in p.attrs("a", "href")


def test_every_string_from_data_is_escaped():
    page = _page(title=EVIL, facts=[(EVIL, EVIL)], notes=[EVIL],
                 metrics={EVIL: {"shape_rmse": 1.0, EVIL: EVIL, "values_per_dim": [0.5, 0.25]}},
                 curves=[Figure(np.zeros((4, 4, 3), np.uint8), EVIL)], trajectory_note=EVIL,
                 videos=[Video("odd <name> \"x\" & y#z?.mp4", EVIL)], footer=EVIL)
    text = render_page(page)
    assert "<script" not in text and "alert('x')" not in text
    assert text.count("&lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt;&amp;&quot;quote&quot;") >= 9
    p = check_offline(text)
    # the odd file name is one relative link, percent-encoded: no query, fragment or attribute break
    assert p.attrs("video", "src") == ["odd%20%3Cname%3E%20%22x%22%20%26%20y%23z%3F.mp4"]
    assert "0.50, 0.25" in " ".join(p.text)                          # further numbers, in the details table


@pytest.mark.parametrize("path", ["http://example.org/x.mp4", "https:x.mp4", "//host/x.mp4", "/etc/passwd",
                                  "javascript:alert(1)", "C:/videos/x.mp4", "\\\\server\\x.mp4"])
def test_links_are_relative_paths_only(path):
    with pytest.raises(RenderError, match="relative path"):
        relative_href(path)
    assert relative_href("../demo.mp4") == "../demo.mp4"


def test_png_data_uri_refuses_non_images():
    with pytest.raises(RenderError, match="RGB uint8"):
        png_data_uri(np.zeros((4, 4), np.float32))
    with pytest.raises(RenderError, match="png or jpeg"):
        png_data_uri(np.zeros((4, 4, 3), np.uint8), "gif")


def test_empty_sections_say_so():
    text = render_page(ReportPage(title="t"))
    body = " ".join(Tags(text).text)
    for note in ("no metrics", "no training history", "no key frames", "no videos beside this report"):
        assert note in body
