"""The exception hierarchy of talkinghead.

Every error the library raises on purpose derives from :class:`TalkingHeadError`,
so a caller can catch one type.  Each domain has its own subclass, and errors
about a file say which file (and line, where there is one)::

    TalkingHeadError
    ├── MissingDependencyError   an optional extra (torch, mediapipe, matplotlib, festival) is absent
    ├── FileFormatError          a file cannot be read: names the path and, where known, the line
    │   ├── ModelFileError       wrong / old / corrupt model or checkpoint file
    │   ├── AlignmentError       malformed alignment or label file
    │   ├── LandmarkError        malformed landmark file or landmark array
    │   └── CorpusError          corpus directory or manifest is inconsistent
    ├── NetworkError             bad topology, shapes or parameters in talkinghead.nn
    ├── TrainingError            training cannot go on (e.g. NaN/Inf loss)
    ├── ExerciseError            an exercise file or bug-hunt directory of talkinghead.learn is unusable
    ├── PhoneSetError            unknown phone symbol or bad phone-set file
    ├── AAMError                 appearance-model build / projection problems
    ├── TTSError                 text-to-speech front end failed
    ├── RenderError              rendering or video/audio output failed
    │   └── VideoError           video could not be read or written
    ├── OutputError              an output would destroy an input, or has the wrong suffix
    ├── DirectoryInUseError      another process holds the lock of an output directory
    └── AudioError               audio too short, silent or of a bad shape for acoustic features / sync
"""

from __future__ import annotations


class TalkingHeadError(Exception):
    """Base class of every error raised by talkinghead on purpose."""


class MissingDependencyError(TalkingHeadError, ImportError):
    """An optional dependency is needed for this call but is not installed.

    The message says which package (or Debian package) and how to install it.
    """

    def __init__(self, package: str, purpose: str, install: str | None = None):
        self.package = package
        self.purpose = purpose
        self.install = install or f"pip install {package}"
        super().__init__(
            f"{package} is needed for {purpose} but is not installed; install it with: {self.install}"
        )


class FileFormatError(TalkingHeadError, ValueError):
    """A file could not be parsed.  ``path`` and ``line`` (1-based) say where."""

    def __init__(self, message: str, path=None, line: int | None = None):
        self.path = None if path is None else str(path)
        self.line = line
        where = ""
        if self.path is not None:
            where = self.path + (f":{line}" if line is not None else "") + ": "
        elif line is not None:
            where = f"line {line}: "
        self.reason = message
        super().__init__(where + message)


class ModelFileError(FileFormatError):
    """A model or checkpoint file is of the wrong kind, an unknown version, or corrupt."""


class AlignmentError(FileFormatError):
    """An alignment / label file is malformed, or an alignment is invalid."""


class DurationError(AlignmentError):
    """An alignment longer than the cap on one utterance (:data:`talkinghead.labels.encode.MAX_SECONDS`)."""


class LandmarkError(FileFormatError):
    """A landmark file or landmark array is malformed (NaN, wrong count, outside the image...)."""


class CorpusError(FileFormatError):
    """A corpus directory or manifest is missing pieces or is inconsistent."""


class NetworkError(TalkingHeadError, ValueError):
    """Bad topology, shapes, dtypes or parameter names in :mod:`talkinghead.nn`."""


class TrainingError(TalkingHeadError, RuntimeError):
    """Training cannot continue (for example the loss became NaN or Inf)."""


class ExerciseError(TalkingHeadError, ValueError):
    """A student's exercise file cannot be loaded, or a bug-hunt directory is missing or damaged
    (:mod:`talkinghead.learn`); the message names the file."""


class PhoneSetError(TalkingHeadError, ValueError):
    """A phone symbol is not in the phone set, or a phone-set file is malformed."""


class AAMError(TalkingHeadError, ValueError):
    """Building, projecting with or reconstructing from an appearance model failed."""


class TTSError(TalkingHeadError, RuntimeError):
    """The text-to-speech front end failed."""


class RenderError(TalkingHeadError, RuntimeError):
    """Rendering or writing the output failed."""


class VideoError(RenderError):
    """A video could not be read or written."""


class OutputError(TalkingHeadError, ValueError):
    """An output path would overwrite, delete or write inside an input, or has a suffix its kind
    of file does not take (:func:`talkinghead.outputs.check_output`)."""


class DirectoryInUseError(TalkingHeadError, RuntimeError):
    """Another process holds the lock of an output directory (:func:`talkinghead.outputs.directory_lock`):
    ``DIR: in use by PID N since T``."""

    def __init__(self, message: str, path=None):
        self.path = None if path is None else str(path)
        super().__init__((f"{self.path}: " if self.path else "") + message)


class AudioError(TalkingHeadError, ValueError):
    """Audio that acoustic features or the lip-sync measure cannot use (:mod:`talkinghead.audio`):
    empty, too short for one analysis window, not mono, or not finite."""
