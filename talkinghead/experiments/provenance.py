"""Where a result came from: the command, the commit, the date and a one-line machine description.

Every experiment that writes a ``results.json`` (``sweep``, ``compare``) records
:func:`provenance` beside it, so that a results page built from the files
(``talkinghead results build``) can put each table under the command that made it.
"""

from __future__ import annotations

import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path


def commit() -> str:
    """The short git commit of the installed talkinghead tree (``+dirty`` with uncommitted changes),
    or ``"unknown"`` outside a git checkout."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if dirty else "") if head else "unknown"


def machine() -> str:
    """One line: ``"2 cores x86_64, Python 3.11, numpy 2.4, load 3.1"`` (load: the 1-minute average)."""
    import numpy as np

    load = f", load {os.getloadavg()[0]:.1f}" if hasattr(os, "getloadavg") else ""
    return (f"{os.cpu_count()} cores {platform.machine()}, Python {platform.python_version_tuple()[0]}."
            f"{platform.python_version_tuple()[1]}, numpy {'.'.join(np.__version__.split('.')[:2])}{load}")


def command(argv=None) -> str:
    """The command line as typed: ``talkinghead`` and the arguments (``sys.argv[1:]`` by default)."""
    return "talkinghead " + shlex.join(list(sys.argv[1:] if argv is None else argv))


def provenance(argv=None) -> dict:
    """``{"command", "commit", "date" (UTC, ISO 8601), "machine"}`` of this process."""
    return {"command": command(argv), "commit": commit(), "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "machine": machine()}
