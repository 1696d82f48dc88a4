"""Rendering: predicted AAM trajectories -> photo-real frames -> video with audio.

* :mod:`~talkinghead.render.composite` — masks, feathering, Poisson blending, colour matching
* :mod:`~talkinghead.render.background` — background clips and ping-pong / segment selection
* :mod:`~talkinghead.render.renderer` — :class:`Renderer` (``v -> shape, texture -> warp -> stitch``)
* :mod:`~talkinghead.render.sidebyside` — ground truth | prediction | other, with captions

Video and audio files are read and written by :mod:`talkinghead.video`.
"""

from talkinghead.render.background import Background, background_indices, pingpong_indices
from talkinghead.render.composite import BLENDS, Compositor, feather_mask, match_colour, poisson_blend
from talkinghead.render.renderer import Renderer, reconstruct_batch
from talkinghead.render.sidebyside import compose_panels, side_by_side

__all__ = [
    "BLENDS",
    "Background",
    "Compositor",
    "background_indices",
    "compose_panels",
    "feather_mask",
    "match_colour",
    "pingpong_indices",
    "poisson_blend",
    "reconstruct_batch",
    "Renderer",
    "side_by_side",
]
