"""The one rule for outputs, and the lock of an output directory.

Every command that writes calls :func:`check_output` before it deletes or writes anything:

* an output path equal to one of the command's inputs (the same file by any name: a
  symlink, a hard link, ``./x`` against ``x``) is refused;
* an output inside an input *directory* the command reads wholesale (an image directory
  of frames, a directory of ``.pts`` landmarks) is refused;
* an output directory about to be *replaced* (``--overwrite``) that holds one of the inputs
  is refused: the inputs would be deleted before they are read;
* an output whose suffix is not one of those its kind of file takes is refused.

Each refusal is an :class:`~talkinghead.errors.OutputError` naming both paths, raised before
any byte is written.

:func:`directory_lock` gives one writer at a time to an output directory (a run, a corpus, a
sweep, a demo, an A/B kit): a second writer gets ``in use by PID N since T``.  The lock is an
advisory ``flock(2)`` on ``DIR/.talkinghead.lock`` (``man 2 flock``): the kernel drops it when
its process dies, however it dies, so a lock left by a killed process is taken over by the next
writer without any guessing from PIDs.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import time
from pathlib import Path
from typing import Iterable, Iterator, Mapping

from talkinghead.errors import DirectoryInUseError, OutputError

#: The lock file of an output directory (kept out of every "is this directory empty?" check).
LOCK_NAME = ".talkinghead.lock"


def _real(path) -> Path:
    """``path`` absolute with symlinks resolved (existing or not)."""
    return Path(os.path.realpath(os.path.abspath(os.fspath(path))))


def same_file(a, b) -> bool:
    """True when ``a`` and ``b`` name the same file: equal resolved paths, or (both existing)
    the same device and inode (a hard link)."""
    if _real(a) == _real(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def is_inside(path, directory) -> bool:
    """True when ``path`` lies strictly inside ``directory`` (after resolving symlinks)."""
    p, d = _real(path), _real(directory)
    return p != d and d in p.parents


def _items(inputs) -> list[tuple[str, Path]]:
    if inputs is None:
        return []
    if isinstance(inputs, Mapping):
        pairs = inputs.items()
    else:
        pairs = inputs
    out = []
    for label, path in pairs:
        if path is None:
            continue
        if isinstance(path, (list, tuple)):
            out += [(label, Path(p)) for p in path if p is not None]
        else:
            out.append((label, Path(path)))
    return out


def check_output(output, inputs: Mapping | Iterable = (), *, suffixes: Iterable[str] | None = None,
                 kind: str = "output", replaces: bool = False, option: str = "-o") -> Path:
    """Refuse ``output`` when writing it would destroy or change an input (see the module text).

    ``inputs``: ``{label: path or [paths]}`` (or ``(label, path)`` pairs), e.g.
    ``{"--background": bg}``; a label is what the user typed, so the message says where the
    input came from.  An input that is a directory counts as read wholesale: no output inside it.
    ``suffixes``: the suffixes (lower case, with the dot; ``""`` for a directory) this kind of
    output takes.  ``replaces``: ``output`` is a directory about to be replaced, so no input may
    lie inside it.  Returns ``Path(output)``; raises :class:`OutputError` naming the paths.
    """
    out = Path(output)
    for label, inp in _items(inputs):
        if same_file(out, inp):
            raise OutputError(f"{option} {out} is the input {label} {inp}: writing it would destroy the input; "
                              "choose another output name")
        if inp.is_dir() and is_inside(out, inp):
            raise OutputError(f"{option} {out} lies inside the input {label} {inp}: choose an output outside it")
        if replaces and is_inside(inp, out):
            raise OutputError(f"the input {label} {inp} lies inside {out}, which {option} would replace: "
                              "move the inputs out first or choose another output directory")
    if suffixes is not None:
        suffixes = tuple(suffixes)
        suf = out.suffix.lower()
        if suf not in suffixes and not ("" in suffixes and out.is_dir()):
            shown = ", ".join(s if s else "a directory" for s in suffixes)
            raise OutputError(f"{option} {out}: a {kind} must end in {shown} (got {suf or 'no suffix'!r})")
    return out


def symlinks_leaving(root, names: Iterable[str] | None = None) -> list[tuple[Path, Path]]:
    """The symbolic links under ``root`` (only the top-level entries ``names`` and what lies
    under them, when given) whose target resolves outside ``root``: ``[(link, target), ...]``.

    The rule of every output tree (a corpus, a run, a sweep, a kit): a symlink that leaves the
    tree is refused, because writing through it would write (or ``--overwrite`` delete) files
    that the tree does not own.  Links that stay inside the tree are fine."""
    root = Path(root)
    if not root.is_dir():
        return []
    base = _real(root)
    tops = [root / n for n in names] if names is not None else list(root.iterdir())
    found = []
    for top in tops:
        stack = [top]
        while stack:
            p = stack.pop()
            if p.is_symlink():
                target = _real(p)
                if target != base and base not in target.parents:
                    found.append((p, target))
                continue
            if p.is_dir():
                with contextlib.suppress(OSError):
                    stack.extend(p.iterdir())
    return found


def refuse_symlinks_leaving(root, names: Iterable[str] | None = None, what: str = "directory") -> None:
    """Raise :class:`OutputError` naming the first link of :func:`symlinks_leaving`."""
    found = symlinks_leaving(root, names)
    if found:
        link, target = found[0]
        more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
        raise OutputError(f"{link} is a symlink to {target}, outside the {what} {root}{more}: talkinghead writes "
                          "only inside its own tree; replace the link by a directory or copy")


def refuse_path_leaving(root, path, what: str = "directory") -> Path:
    """``path`` (to be written, under ``root``) unless a symlink on the way takes it outside
    ``root``; then :class:`OutputError` naming both.  Cheap: one ``realpath``."""
    p = Path(path)
    target, base = _real(p), _real(root)
    if target != base and base not in target.parents:
        raise OutputError(f"{p} resolves to {target}, outside the {what} {root} (through a symlink): talkinghead "
                          "writes only inside its own tree; replace the link by a directory or copy")
    return p


# ----------------------------------------------------------------------------- the lock

def _holder(path: Path) -> str:
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
        pid, since = int(info["pid"]), float(info["since"])
    except (OSError, ValueError, KeyError, TypeError):
        return "another process"
    when = time.strftime("%Y-%m-%d %H:%M:%S %Z", time.localtime(since))
    host = info.get("host")
    return f"PID {pid}" + (f" on {host}" if host and host != socket.gethostname() else "") + f" since {when}"


@contextlib.contextmanager
def directory_lock(directory, what: str = "directory", beside: bool = False) -> Iterator[Path]:
    """Hold the lock of output ``directory`` (made if absent) for the ``with`` block.

    ``beside``: the lock file is ``.<name>.talkinghead.lock`` in the parent directory instead (for
    an output built elsewhere and renamed into place whole, like an A/B kit; ``directory`` is then
    not made).

    A second holder, in this process or another, gets :class:`DirectoryInUseError`:
    ``DIR: in use by PID N since T (another talkinghead writes there)``.  Re-entrant within
    one process for the same directory would hide bugs, so it is not: nest no locks on one DIR.
    The lock file holds ``{"pid", "since", "host"}`` for that message; it is removed on release,
    and so is ``directory`` when the lock made it and nothing else was written there.
    """
    import fcntl

    d = Path(directory)
    if d.exists() and not d.is_dir():
        raise OutputError(f"{d}: exists and is not a directory (expected the {what} directory)")
    created = not d.exists() and not beside
    if beside:
        d.parent.mkdir(parents=True, exist_ok=True)
        path = d.parent / f".{d.name}{LOCK_NAME}"
    else:
        d.mkdir(parents=True, exist_ok=True)
        path = d / LOCK_NAME
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise
            raise DirectoryInUseError(f"{what} in use by {_holder(path)} (another talkinghead writes there; "
                                      "wait for it or choose another directory)", d) from None
        try:  # the file we locked may have been removed by its last holder meanwhile: lock the new one
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps({"pid": os.getpid(), "since": time.time(), "host": socket.gethostname()}).encode())
        yield d
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)
        if created:  # a writer that failed before writing anything leaves no empty directory behind
            with contextlib.suppress(OSError):
                d.rmdir()


def locks_directory(param: str, what: str = "directory"):
    """Decorator: run the function holding :func:`directory_lock` on its argument ``param``
    (by name or position), e.g. ``@locks_directory("out", "corpus")`` on a corpus builder."""
    import functools
    import inspect

    def wrap(fn):
        sig = inspect.signature(fn)

        @functools.wraps(fn)
        def locked(*args, **kwargs):
            bound = sig.bind(*args, **kwargs)
            with directory_lock(bound.arguments[param], what):
                return fn(*args, **kwargs)

        return locked

    return wrap
