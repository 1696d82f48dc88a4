"""The [tracker] install (``pip install -e ".[tracker]"`` then ``python -m
talkinghead.corpus.mediapipe_wheel``) leaves one OpenCV: one ``opencv-*`` distribution, a clean
``pip check``, a working ``import cv2``.  Runs where mediapipe is installed (CI installs it so)."""

import base64
import hashlib
import json
import subprocess
import sys
import zipfile

import pytest

from talkinghead.corpus.mediapipe_wheel import rewrite_metadata, rewrite_wheel


def test_metadata_rewrite_swaps_the_gui_opencv_for_the_headless_one_and_drops_jax():
    meta = ("Metadata-Version: 2.1\nName: mediapipe\nVersion: 0.10.14\nRequires-Dist: absl-py\n"
            "Requires-Dist: jax\nRequires-Dist: jaxlib\nRequires-Dist: opencv-contrib-python\n"
            "Requires-Dist: protobuf <5,>=4.25.3\n\nlong description: opencv-contrib-python\n")
    out = rewrite_metadata(meta)
    reqs = [ln.split(":", 1)[1].strip() for ln in out.splitlines() if ln.startswith("Requires-Dist:")]
    assert reqs == ["absl-py", "opencv-contrib-python-headless", "protobuf <5,>=4.25.3"]
    assert out.endswith("long description: opencv-contrib-python\n")


def test_the_rewritten_wheel_records_the_new_metadata_hash(tmp_path):
    src = tmp_path / "in" / "mediapipe-0.10.14-cp311-none-any.whl"
    src.parent.mkdir()
    meta = "Name: mediapipe\nRequires-Dist: opencv-contrib-python\n"
    with zipfile.ZipFile(src, "w") as z:
        z.writestr("mediapipe/__init__.py", "")
        z.writestr("mediapipe-0.10.14.dist-info/METADATA", meta)
        z.writestr("mediapipe-0.10.14.dist-info/RECORD", "mediapipe/__init__.py,sha256=x,0\n"
                   "mediapipe-0.10.14.dist-info/METADATA,sha256=old,1\nmediapipe-0.10.14.dist-info/RECORD,,\n")
    out = rewrite_wheel(src, tmp_path / "out" / src.name)
    with zipfile.ZipFile(out) as z:
        new = z.read("mediapipe-0.10.14.dist-info/METADATA")
        record = z.read("mediapipe-0.10.14.dist-info/RECORD").decode()
    digest = base64.urlsafe_b64encode(hashlib.sha256(new).digest()).rstrip(b"=").decode()
    assert b"opencv-contrib-python-headless" in new
    assert f"mediapipe-0.10.14.dist-info/METADATA,sha256={digest},{len(new)}" in record.splitlines()


def test_the_tracker_install_leaves_one_opencv():
    pytest.importorskip("mediapipe")
    listing = subprocess.run([sys.executable, "-m", "pip", "list", "--format=json"], capture_output=True, text=True)
    names = [d["name"].lower() for d in json.loads(listing.stdout)]
    assert [n for n in names if n.startswith("opencv")] == ["opencv-contrib-python-headless"], names
    check = subprocess.run([sys.executable, "-m", "pip", "check"], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    cv = subprocess.run([sys.executable, "-c", "import cv2, mediapipe.python.solutions.face_mesh; "
                         "print(cv2.__version__)"], capture_output=True, text=True)
    assert cv.returncode == 0 and cv.stdout.strip(), cv.stderr
