"""Work spaces: named scratch arrays that survive between calls (private; used by the kernels).

Why: fresh arrays of a training step's size are served by ``mmap`` and page-faulted in again on
every step; a work space keeps them (measurements in docs/performance.md, section "nn").
"""

from __future__ import annotations

import numpy as np

__all__ = ["Workspace", "scratch"]


class Workspace:
    """Named scratch arrays that survive between calls, so that repeated forward / backward passes
    allocate nothing.

    ``get(name, shape, dtype)`` returns a view of a flat buffer that only grows (to the largest
    size asked for under that name), so minibatches of different lengths T share it too.  Content
    is **not** initialised (like ``np.empty``), and an array handed out under a name is
    overwritten by the next ``get`` of that name: only results that do not escape the caller may
    live here.  ``nbytes`` is the memory held; :meth:`clear` releases it.
    """

    def __init__(self):
        self._bufs: dict[str, np.ndarray] = {}

    def get(self, name: str, shape: tuple, dtype) -> np.ndarray:
        dtype = np.dtype(dtype)
        n = 1
        for d in shape:
            n *= int(d)
        buf = self._bufs.get(name)
        if buf is None or buf.dtype != dtype or buf.size < n:
            buf = _aligned_empty(n, dtype)
            self._bufs[name] = buf
        return buf[:n].reshape(shape)

    @property
    def nbytes(self) -> int:
        return sum(b.nbytes for b in self._bufs.values())

    def clear(self) -> None:
        self._bufs.clear()


def _aligned_empty(n: int, dtype, align: int = 4096) -> np.ndarray:
    """``np.empty(n, dtype)`` starting on an ``align``-byte (page) boundary (why: numpy's large
    arrays start 16 bytes into a page, so 64-byte vector accesses straddle cache lines)."""
    dtype = np.dtype(dtype)
    raw = np.empty(n * dtype.itemsize + align, dtype=np.uint8)
    start = (-raw.__array_interface__["data"][0]) % align
    return raw[start:start + n * dtype.itemsize].view(dtype)


def scratch(ws: Workspace | None, name: str, shape: tuple, dtype) -> np.ndarray:
    """``ws.get(name, shape, dtype)``, or a fresh ``np.empty`` when there is no work space."""
    return np.empty(shape, dtype=dtype) if ws is None else ws.get(name, shape, dtype)
