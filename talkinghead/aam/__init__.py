"""Lower-face Active Appearance Model (Section 3.2 of Fan et al. 2015).

Landmark files and schemes (:mod:`.landmarks`), similarity / Procrustes pose
normalisation (:mod:`.procrustes`), exact and streaming EM-PCA (:mod:`.pca`),
piecewise-affine warps (:mod:`.warp`) and the AAM itself (:mod:`.model`).
See ``docs/aam.md`` for formats and coordinate conventions.
"""

from talkinghead.aam.landmarks import (
    IBUG68,
    SCHEMES,
    LandmarkScheme,
    read_landmark_sequence,
    read_landmarks,
    read_ljson,
    read_pts,
    validate_landmarks,
    write_landmark_sequence,
    write_ljson,
    write_pts,
)
from talkinghead.aam.model import AAM
from talkinghead.aam.pca import PCA, AffineRows, RowStore, choose_n_components, em_pca, pca_exact, principal_angles
from talkinghead.aam.procrustes import Similarity, generalized_procrustes, procrustes, similarity_align
from talkinghead.aam.warp import (
    PiecewiseAffineWarp,
    barycentric_coords,
    barycentric_weights_matrix,
    raster_index_map,
    triangle_affines,
    triangle_index_map,
    triangulate,
    warp_maps,
)

__all__ = [
    "AAM",
    "AffineRows",
    "IBUG68",
    "SCHEMES",
    "LandmarkScheme",
    "PCA",
    "PiecewiseAffineWarp",
    "RowStore",
    "Similarity",
    "barycentric_coords",
    "barycentric_weights_matrix",
    "choose_n_components",
    "em_pca",
    "generalized_procrustes",
    "pca_exact",
    "principal_angles",
    "procrustes",
    "raster_index_map",
    "read_landmark_sequence",
    "read_landmarks",
    "read_ljson",
    "read_pts",
    "similarity_align",
    "triangle_affines",
    "triangle_index_map",
    "triangulate",
    "validate_landmarks",
    "warp_maps",
    "write_landmark_sequence",
    "write_ljson",
    "write_pts",
]
