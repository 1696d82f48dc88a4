"""Pictures of a model: the mean face and its modes of variation (no plotting library needed)."""

from __future__ import annotations

import cv2
import numpy as np

from talkinghead.errors import AAMError

__all__ = ["modes_grid"]


def modes_grid(aam, n_modes: int = 5, sd: float = 2.0, kind: str = "appearance", pad: int = 4) -> np.ndarray:
    """An RGB uint8 image grid: one row per mode ``i`` of ``kind`` (``"appearance"``),
    columns ``-sd·σ_i``, mean, ``+sd·σ_i`` — each cell the model instance (texture warped
    onto its shape) in the reference frame.  Returns ``(rows·(H+pad)+pad, 3·(W+pad)+pad, 3)``."""
    if kind != "appearance":
        raise AAMError("only appearance modes are drawn")
    n = int(min(n_modes, aam.n_appearance_))
    h, w = aam.reference_size_
    grid = np.full((n * (h + pad) + pad, 3 * (w + pad) + pad, 3), 255, np.uint8)
    for i in range(n):
        sigma = float(np.sqrt(max(aam.appearance_variances_[i], 0.0)))
        for j, k in enumerate((-sd, 0.0, sd)):
            v = np.zeros(aam.n_appearance_)
            v[i] = k * sigma
            img, mask = aam.instance_image(v)
            cell = np.where(mask[..., None], img, 255).astype(np.uint8)
            y0, x0 = pad + i * (h + pad), pad + j * (w + pad)
            grid[y0:y0 + h, x0:x0 + w] = cell
        cv2.putText(grid, str(i + 1), (2, pad + i * (h + pad) + 12), cv2.FONT_HERSHEY_PLAIN, 0.8, (200, 0, 0), 1)
    return grid
