"""Install MediaPipe 0.10.14 beside the project's headless OpenCV, leaving exactly one OpenCV.

``pip install mediapipe==0.10.14`` pulls ``opencv-contrib-python`` (the GUI build) next to the
``opencv-contrib-python-headless`` that talkinghead needs.  Both distributions write the same
``cv2/`` package, so the second one overwrites the first's files and removing either later breaks
``import cv2``.  MediaPipe only needs *an* OpenCV: the Face Mesh solution calls no GUI function.
It also lists jax and jaxlib (used by its model-maker tools, not by the solutions; ~100 MB).

So this installer (``python -m talkinghead.corpus.mediapipe_wheel``, after
``pip install -e ".[tracker]"``, which installs MediaPipe's other dependencies) does:

1. ``pip download mediapipe==0.10.14 --no-deps`` (or takes a wheel you already have: ``--wheel``);
2. rewrites the wheel's ``METADATA``: ``Requires-Dist: opencv-contrib-python`` becomes
   ``opencv-contrib-python-headless`` and the jax / jaxlib lines are dropped; ``RECORD`` gets the new
   file's hash (PEP 376 / PEP 427: ``sha256=<urlsafe base64, no padding>,<size>``);
3. ``pip install --no-deps`` of the rewritten wheel.

Afterwards ``pip list`` shows one ``opencv-*`` distribution, ``pip check`` is clean and
``import cv2`` works (``tests/corpus/test_corpus_trackers_install.py`` checks all three where the
extra is installed).  The wheel's code and models are unchanged (Apache-2.0 allows the change).
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

VERSION = "0.10.14"
#: Requirement lines of the wheel's METADATA -> their replacement (None: dropped).
REWRITE = {"opencv-contrib-python": "opencv-contrib-python-headless", "jax": None, "jaxlib": None}


def _requirement_name(line: str) -> str:
    """``"Requires-Dist: attrs >=19.1.0"`` -> ``"attrs"``."""
    spec = line.split(":", 1)[1].strip()
    for stop in " <>=!~;[(":
        spec = spec.split(stop, 1)[0]
    return spec.strip().lower()


def rewrite_metadata(text: str) -> str:
    """The METADATA text with the requirements of :data:`REWRITE` replaced or dropped."""
    out = []
    for line in text.splitlines(keepends=True):
        if line.startswith("Requires-Dist:") and _requirement_name(line) in REWRITE:
            new = REWRITE[_requirement_name(line)]
            if new is not None:
                out.append(f"Requires-Dist: {new}\n")
            continue
        out.append(line)
    return "".join(out)


def _record_hash(data: bytes) -> str:
    return "sha256=" + base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode("ascii")


def rewrite_wheel(src: Path, dst: Path) -> Path:
    """Copy wheel ``src`` to ``dst`` (same file name) with METADATA rewritten and RECORD updated."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(src) as zin:
        names = zin.namelist()
        meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
        record = next(n for n in names if n.endswith(".dist-info/RECORD"))
        new_meta = rewrite_metadata(zin.read(meta).decode("utf-8")).encode("utf-8")
        lines = []
        for row in zin.read(record).decode("utf-8").splitlines():
            if row.split(",", 1)[0] == meta:
                row = f"{meta},{_record_hash(new_meta)},{len(new_meta)}"
            lines.append(row)
        new_record = ("\n".join(lines) + "\n").encode("utf-8")
        with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
            for info in zin.infolist():
                data = new_meta if info.filename == meta else new_record if info.filename == record \
                    else zin.read(info.filename)
                zout.writestr(info, data)
    return dst


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m talkinghead.corpus.mediapipe_wheel",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--wheel", type=Path, default=None,
                   help=f"a mediapipe-{VERSION} wheel already downloaded (default: pip download it)")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="talkinghead-mediapipe-") as tmp:
        tmp = Path(tmp)
        if args.wheel is None:
            subprocess.run([sys.executable, "-m", "pip", "download", "-q", "--no-deps", f"mediapipe=={VERSION}",
                            "-d", str(tmp / "dl")], check=True)
            src = next((tmp / "dl").glob("mediapipe-*.whl"))
        else:
            src = args.wheel
        if f"mediapipe-{VERSION}-" not in src.name:
            print(f"error: {src}: not a mediapipe {VERSION} wheel", file=sys.stderr)
            return 2
        whl = rewrite_wheel(src, tmp / "out" / src.name)
        subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--force-reinstall", str(whl)],
                       check=True)
    print(f"installed mediapipe {VERSION} requiring opencv-contrib-python-headless (one OpenCV), without jax")
    return 0


if __name__ == "__main__":
    sys.exit(main())
