"""The lower-face Active Appearance Model of Section 3.2 (Eqs. 1–8).

Per frame, from full 68-point landmarks ``L (68, 2)`` in frame pixels and the RGB frame:

1. Pose: the similarity ``T`` that best maps the frame's *stable* points onto the
   reference stable points (:meth:`AAM.pose`; frame -> normalised frame).
2. Shape ``s = vec(T(L[lower_face]))`` — x0, y0, x1, y1 ... of the lower-face points
   in the normalised frame; shape model ``s ≈ s̄ + P_s b_s`` (Eqs. 1–3).
3. Texture ``t``: the frame sampled by the piecewise-affine warp from the mean shape
   ``s̄`` (the reference mesh, in the same normalised frame) to the frame's own
   lower-face landmarks — RGB of every reference pixel inside the mesh, pixels in
   row-major order, channels R, G, B, flattened pixel-major; texture model
   ``t ≈ t̄ + P_t b_t`` (Eqs. 4–5; ``P_t`` by streaming EM-PCA).
4. Appearance: ``b = [W_s b_s; b_t]`` with ``W_s = r I`` and a third PCA ``b ≈ Q c``
   (Eq. 6); ``v = c`` is the appearance vector.  ``shape_weight`` chooses ``r``:
   ``"cootes"`` (default) ``r² = Σλ_t / Σλ_s`` (Cootes, Edwards & Taylor 2001: shape and
   texture in comparable units), ``"none"`` ``r = 1`` (Eq. 6 as printed, which has no
   weight), or a number.
5. Reconstruction (Eqs. 7–8): ``s = s̄ + P_s W_s⁻¹ Q_s c``, ``t = t̄ + P_t Q_t c``.

The normalised frame *is* the reference image's pixel frame: the reference stable
points are scaled to the training frames' mean size and shifted so the mean
lower-face shape sits ``margin`` pixels inside an image of ``reference_size_``.
"""

from __future__ import annotations

import logging
import time
from typing import Iterable

import cv2
import numpy as np

from talkinghead.aam.landmarks import IBUG68, LandmarkScheme, validate_landmarks
from talkinghead.aam.pca import AffineRows, RowStore, choose_n_components, em_pca, pca_exact
from talkinghead.aam.procrustes import Similarity, generalized_procrustes, similarity_align
from talkinghead.aam.warp import PiecewiseAffineWarp, triangulate, warp_maps
from talkinghead.errors import AAMError, LandmarkError
from talkinghead.fileio import load_npz, save_npz

log = logging.getLogger(__name__)

__all__ = ["AAM", "MAX_SD", "clip_to_model_range"]

FORMAT = "talkinghead.aam"
VERSION = 1


def _tqdm(iterable, enabled, **kw):
    if not enabled:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, **kw)


def _resolve_count(requested, fallback_energy, variances, total) -> int:
    """Paper defaults are counts (66 / 100 / 87); where the data has fewer dimensions
    than asked for, fall back to the energy fraction (99 % / 87 % ...)."""
    var = np.asarray(variances)
    if isinstance(requested, (int, np.integer)) and not isinstance(requested, bool) and requested > len(var):
        k = choose_n_components(var, fallback_energy, total)
        log.info("asked for %d components but the data has %d; keeping %d (%.0f %% energy)",
                 requested, len(var), k, 100 * fallback_energy)
        return k
    return choose_n_components(var, requested, total)


#: Appearance parameters further than this many standard deviations (of the AAM's appearance
#: modes, ``sqrt(appearance_variances_)``) from the mean are clipped: no face of the training data
#: is near, the reconstruction is noise, and huge values (1e12) make the warp and the float-to-uint8
#: cast slow and noisy.
MAX_SD = 10.0


def clip_to_model_range(V: np.ndarray, aam, max_sd: float = MAX_SD,
                        hint: str = "parameters of another model, or of other units?") -> np.ndarray:
    """``V (T, n_a)`` with every value beyond ``max_sd`` standard deviations of its mode clipped
    to it, and a warning naming the frames (first five) and the largest deviation.  The sd of a
    mode is ``sqrt(appearance_variances_)``, at least 1e-3 of the largest.  ``hint`` ends the warning
    (its likely cause).  Used by the renderer, ``aam project`` and ``evaluate``."""
    sd = np.sqrt(np.maximum(np.asarray(aam.appearance_variances_, dtype=np.float64), 0.0))
    # modes of (numerically) no variance, kept with n_appearance=None, take a floor of 1e-3 of the
    # largest sd: their own sd is rounding noise, and a value along them changes the face little
    sd = np.maximum(sd, 1e-3 * max(float(sd.max(initial=0.0)), 1e-300))
    z = np.abs(V) / sd
    far = (z > max_sd).any(axis=1)
    if not far.any():
        return V
    frames = np.flatnonzero(far)
    shown = ", ".join(str(int(f)) for f in frames[:5]) + (" ..." if len(frames) > 5 else "")
    log.warning("appearance parameters of %d frame(s) (%s) lie up to %.3g sd from the AAM mean; clipped to "
                "+/-%g sd (%s)", len(frames), shown, float(z.max()), max_sd, hint)
    return np.clip(V, -max_sd * sd, max_sd * sd)


class AAM:
    """Lower-face AAM: ``AAM(**params).fit(frames, landmarks)`` or ``AAM.build(...)``.

    Parameters
    ----------
    n_shape, n_texture, n_appearance : int, float in (0, 1], or None
        Components kept: a count, an energy fraction, or all (None).  Defaults are
        the paper's 66 / 100 / 87; a count larger than the data supports falls back
        to ``shape_energy`` / ``texture_energy`` / ``appearance_energy``.
    scheme : LandmarkScheme
        Landmark layout (default :data:`IBUG68`); ``model_group`` names the modelled
        points (``"lower_face"``), ``pose_group`` the pose points (``"stable"``).
    margin : float
        Pixels between the mean shape's bounding box and the reference image border.
    scale : float
        Reference size relative to the training frames' mean face size.
    photometric : "none" | "channel"
        Optional photometric normalisation of each texture before the texture PCA:
        ``"channel"`` maps each colour channel to the training set's average channel mean
        and standard deviation, ``t' = (t - μ_i) σ̄ / σ_i + μ̄`` (per frame i, per channel),
        so lighting changes between clips do not use up texture modes; reconstructed
        textures are then in that average lighting.
    texture_method : "auto" | "exact" | "em"
        Texture PCA: exact Gram eigen-decomposition, streaming EM-PCA, or exact when
        the texture matrix fits in ``exact_max_bytes``.
    em_max_iter, em_tol, em_oversample, em_init_rows : EM-PCA controls (see :func:`em_pca`).
    chunk : int
        Frames per chunk in streaming passes.
    seed : int
        Seeds frame sampling and EM-PCA initialisation.
    tmp_dir : path or None
        Where the texture store (uint8, ``frames × pixels × 3`` bytes) is spooled.
    max_outside : float
        How far (pixels) landmarks may lie outside the image before it is an error.
    progress : bool
        Show tqdm bars.
    shape_weight : "cootes" | "none" | float
        The weight ``r`` of the shape parameters in the combined PCA (Eq. 6): ``"cootes"``
        ``r = sqrt(Σλ_t / Σλ_s)``, ``"none"`` ``r = 1`` (the paper's Eq. 6 has no weight),
        or a positive number.  Stored in the model file; files written before this choice
        existed load as ``"cootes"``, which is what they were built with.

    Notes
    -----
    Learned attributes: ``scheme_``, ``model_indices_``, ``pose_indices_``,
    ``reference_pose_points_ (n_pose, 2)``, ``mean_shape_ (N, 2)``,
    ``shape_components_ (2N, n_s)``, ``shape_variances_``, ``triangles_ (M, 3)``,
    ``reference_size_ (H, W)``, ``texture_mean_ (3P,)``, ``texture_components_ (3P, n_t)``,
    ``texture_variances_``, ``shape_weight_`` (r), ``appearance_components_ (n_s + n_t, n_a)``,
    ``appearance_variances_``, ``n_frames_``, ``warp_`` (:class:`PiecewiseAffineWarp`),
    ``texture_info_`` (PCA method, EM iterations) and ``timings_`` (seconds per build stage).
    """

    def __init__(self, n_shape=66, n_texture=100, n_appearance=87, scheme: LandmarkScheme = IBUG68,
                 model_group: str = "lower_face", pose_group: str = "stable", shape_energy: float = 0.99,
                 texture_energy: float = 0.87, appearance_energy: float = 0.98, margin: float = 4.0,
                 scale: float = 1.0, photometric: str = "none", texture_method: str = "auto", exact_max_bytes: int = 1 << 30,
                 em_max_iter: int = 30, em_tol: float = 1e-6, em_oversample: int = 20, em_init_rows: int = 400,
                 chunk: int = 128, seed: int = 0, tmp_dir=None, max_outside: float = 0.0, progress: bool = False,
                 shape_weight="cootes"):
        self.n_shape = n_shape
        self.n_texture = n_texture
        self.n_appearance = n_appearance
        self.scheme = scheme
        self.model_group = model_group
        self.pose_group = pose_group
        self.shape_energy = shape_energy
        self.texture_energy = texture_energy
        self.appearance_energy = appearance_energy
        self.margin = margin
        self.scale = scale
        self.photometric = photometric
        self.texture_method = texture_method
        self.exact_max_bytes = exact_max_bytes
        self.em_max_iter = em_max_iter
        self.em_tol = em_tol
        self.em_oversample = em_oversample
        self.em_init_rows = em_init_rows
        self.chunk = chunk
        self.seed = seed
        self.tmp_dir = tmp_dir
        self.max_outside = max_outside
        self.progress = progress
        self.shape_weight = shape_weight

    # ------------------------------------------------------------------ building

    @classmethod
    def build(cls, frames: Iterable, landmarks, sample: int | None = None, shape_landmarks=None,
              **params) -> "AAM":
        """Build a model: ``AAM(**params).fit(frames, landmarks, sample, shape_landmarks)``.

        ``frames``: iterable of RGB uint8 ``(H, W, 3)`` (a video stream is fine — read once);
        ``landmarks``: ``(T, 68, 2)`` (x, y) frame pixels; ``sample``: use this many random frames;
        ``shape_landmarks``: see :meth:`fit`.
        """
        return cls(**params).fit(frames, landmarks, sample=sample, shape_landmarks=shape_landmarks)

    def _check_landmarks(self, landmarks) -> np.ndarray:
        lm = np.asarray(landmarks, dtype=np.float64)
        n = self.scheme.n_points
        if lm.ndim != 3 or lm.shape[1:] != (n, 2):
            raise LandmarkError(f"landmarks must be (T, {n}, 2) for scheme {self.scheme.name!r}, got {lm.shape}")
        bad = ~np.isfinite(lm).all(axis=(1, 2))
        if bad.any():
            raise LandmarkError(f"frame {int(np.flatnonzero(bad)[0])}: landmarks contain NaN or Inf")
        return lm

    def fit(self, frames: Iterable, landmarks, sample: int | None = None, shape_landmarks=None) -> "AAM":
        """Fit shape, texture and appearance models (see the module docstring for the steps).

        ``shape_landmarks (T, 68, 2)``: the same frames' points seen frontally (the 3D head-pose
        normalisation of :func:`talkinghead.aam.pose3d.frontalize`); the shape model is built from
        them (step 1's 2D similarity is then near the identity) while the textures are still sampled
        under the frame's own ``landmarks``.  The model remembers it (``pose_mode_ = "3d"``) and
        :meth:`project_sequence` then needs them too."""
        t_start = time.perf_counter()
        if self.photometric not in ("none", "channel"):
            raise AAMError(f"photometric must be 'none' or 'channel', got {self.photometric!r}")
        self._check_shape_weight()
        lm = self._check_landmarks(landmarks)
        slm = lm if shape_landmarks is None else self._check_landmarks(shape_landmarks)
        if len(slm) != len(lm):
            raise LandmarkError(f"{len(slm)} frames of shape landmarks for {len(lm)} frames of landmarks")
        self.pose_mode_ = "2d" if shape_landmarks is None else "3d"
        T = len(lm)
        rng = np.random.default_rng(self.seed)
        if sample is not None and sample < T:
            chosen = np.sort(rng.choice(T, size=int(sample), replace=False))
        else:
            chosen = np.arange(T)
        if len(chosen) < 2:
            raise AAMError(f"an AAM needs at least 2 frames, got {len(chosen)}")
        self.scheme_ = self.scheme
        self.model_indices_ = self.scheme.indices(self.model_group)
        self.pose_indices_ = self.scheme.indices(self.pose_group)
        for t in chosen:
            validate_landmarks(lm[t], where=f"frame {t}")
        self._fit_reference(slm[chosen])
        shapes = self._aligned_shapes(slm[chosen])                    # (n, N, 2)
        self._fit_shape(shapes)
        self.triangles_ = triangulate(self.mean_shape_)
        self.warp_ = PiecewiseAffineWarp(self.mean_shape_, self.triangles_, self.reference_size_)
        store = RowStore(3 * self.warp_.n_pixels, directory=self.tmp_dir,
                         in_memory=len(chosen) * 3 * self.warp_.n_pixels <= (64 << 20))
        try:
            stats = self._collect_textures(frames, lm, chosen, store)
            t_textures = time.perf_counter()
            source = store
            if self.photometric == "channel":
                mu, sd = stats[:, 0], stats[:, 1]
                self.photometric_mean_ = mu.mean(axis=0)
                self.photometric_std_ = sd.mean(axis=0)
                gain = self.photometric_std_ / sd
                source = AffineRows(store, gain, self.photometric_mean_ - mu * gain, chunk=max(self.chunk, 256))
            tex_params = self._fit_texture(source, rng)
            t_pca = time.perf_counter()
        finally:
            store.close()
        shape_params = (shapes.reshape(len(shapes), -1) - self._shape_mean_vec()) @ self.shape_components_
        self._fit_appearance(shape_params, tex_params)
        self.n_frames_ = int(len(chosen))
        self._prepare()
        self.timings_ = {"shape_and_textures_s": t_textures - t_start, "texture_pca_s": t_pca - t_textures,
                         "total_s": time.perf_counter() - t_start}
        log.info("AAM built from %d frames: %d shape, %d texture, %d appearance components, %d pixels",
                 self.n_frames_, self.n_shape_, self.n_texture_, self.n_appearance_, self.warp_.n_pixels)
        return self

    def _fit_reference(self, lm: np.ndarray) -> None:
        """Reference pose points: generalised Procrustes mean of the stable points, scaled to the
        mean training face size, placed so the mean lower face sits ``margin`` px inside the image."""
        stable = lm[:, self.pose_indices_]
        mean = generalized_procrustes(stable)
        size = np.sqrt(((stable - stable.mean(axis=1, keepdims=True)) ** 2).sum(axis=2).mean(axis=1)).mean()
        ref = mean * size * float(self.scale)
        lower = _align_batch_to(stable, ref, lm[:, self.model_indices_])
        m = lower.mean(axis=0)
        offset = self.margin - m.min(axis=0)
        self.reference_pose_points_ = ref + offset
        extent = m.max(axis=0) + offset + self.margin
        self.reference_size_ = (int(np.ceil(extent[1])) + 1, int(np.ceil(extent[0])) + 1)

    def _aligned_shapes(self, lm: np.ndarray) -> np.ndarray:
        """Lower-face shapes ``(n, N, 2)`` of ``lm (n, 68, 2)`` mapped into the normalised frame."""
        return _align_batch_to(lm[:, self.pose_indices_], self.reference_pose_points_, lm[:, self.model_indices_])

    def _fit_shape(self, shapes: np.ndarray) -> None:
        """Shape PCA (Eqs. 1–3) of the aligned lower-face shapes."""
        x = shapes.reshape(len(shapes), -1)
        mean, comps, var = pca_exact(x, None)
        total = float(((x - mean) ** 2).sum() / (len(x) - 1))
        k = _resolve_count(self.n_shape, self.shape_energy, var, total)
        self.mean_shape_ = mean.reshape(-1, 2)
        self.shape_components_ = comps[:, :k]
        self.shape_variances_ = var[:k]
        self.shape_total_variance_ = total

    def _collect_textures(self, frames, lm, chosen, store: RowStore) -> np.ndarray:
        """One pass over ``frames``: sample the texture of each chosen frame into ``store`` (uint8).
        Returns per-frame channel statistics ``(n, 2, 3)`` (mean, std) when photometric
        normalisation is on, else an empty ``(0, 2, 3)`` array."""
        want = np.zeros(len(lm), bool)
        want[chosen] = True
        lower = self.model_indices_
        seen = 0
        stats = []
        for t, img in enumerate(_tqdm(frames, self.progress, desc="AAM textures", unit="frame", total=len(lm))):
            seen = t + 1
            if t >= len(lm):
                raise AAMError(f"the video has more frames than the {len(lm)} landmark frames")
            if not want[t]:
                continue
            img = _check_image(img, f"frame {t}")
            validate_landmarks(lm[t], image_size=img.shape[:2], where=f"frame {t}", margin=self.max_outside)
            tex = self.warp_.sample(img, lm[t, lower])
            store.append(tex.reshape(-1))
            if self.photometric != "none":
                stats.append(_channel_stats(tex))
        if seen != len(lm):
            raise AAMError(f"the video has {seen} frames but there are {len(lm)} landmark frames")
        return np.asarray(stats).reshape(-1, 2, 3)

    def _fit_texture(self, store, rng) -> np.ndarray:
        """Texture PCA (Eqs. 4–5): exact for small data, else streaming EM-PCA.  Returns the
        training frames' texture parameters ``(n, n_t)``."""
        n, d = store.n_rows, store.n_cols
        mean = store.mean()
        total = store.total_variance()
        method = self.texture_method
        if method == "auto":
            method = "exact" if n * d * 8 <= self.exact_max_bytes else "em"
        if method not in ("exact", "em"):
            raise AAMError(f"texture_method must be 'auto', 'exact' or 'em', got {self.texture_method!r}")
        if method == "exact":
            data = np.concatenate(list(store.iter_chunks(self.chunk, dtype=np.float64)))
            _, comps, var = pca_exact(data, None)
            k = _resolve_count(self.n_texture, self.texture_energy, var, total)
            comps, var = comps[:, :k], var[:k]
            params = (data - mean) @ comps
            self.texture_info_ = {"method": "exact"}
        else:
            avail = min(n - 1, d)
            req = self.n_texture
            if isinstance(req, (int, np.integer)) and not isinstance(req, bool) and req <= avail:
                k_req, energy = int(req), None
            else:  # EM-PCA finds a leading subspace: cap its size, then cut by energy
                k_req = min(avail, 400)
                energy = float(req) if isinstance(req, float) else (None if req is None else self.texture_energy)
            k_em = min(k_req + self.em_oversample, avail)
            m = min(n, max(self.em_init_rows, 2 * k_em + 2))
            init_rows = np.sort(rng.choice(n, size=m, replace=False))
            _, init, _ = pca_exact(store.rows(init_rows).astype(np.float32), k_em)
            comps, var, params, info = em_pca(
                store, k_req, mean, total_variance=total, oversample=self.em_oversample,
                max_iter=self.em_max_iter, tol=self.em_tol, init=init, rng=rng, chunk=max(self.chunk, 256),
                energy=energy,
            )
            self.texture_info_ = {"method": "em", **{k_: (float(v) if isinstance(v, float) else v)
                                                      for k_, v in info.items()}}
        self.texture_mean_ = mean
        self.texture_components_ = comps.astype(np.float32)
        self.texture_variances_ = var
        self.texture_total_variance_ = float(total)
        return params

    def _check_shape_weight(self) -> None:
        w = self.shape_weight
        if isinstance(w, str) and w in ("cootes", "none"):
            return
        if isinstance(w, (int, float, np.number)) and not isinstance(w, bool) and np.isfinite(w) and w > 0:
            return
        raise AAMError(f"shape_weight must be 'cootes', 'none' or a positive number, got {w!r}")

    def _shape_weight(self) -> float:
        """``r`` of Eq. 6's ``b = [r b_s, b_t]`` from the ``shape_weight`` choice (see the class docstring)."""
        self._check_shape_weight()
        if self.shape_weight == "cootes":
            return float(np.sqrt(self.texture_variances_.sum() / max(self.shape_variances_.sum(), 1e-300)))
        return 1.0 if self.shape_weight == "none" else float(self.shape_weight)

    def _fit_appearance(self, shape_params: np.ndarray, tex_params: np.ndarray) -> None:
        """Appearance PCA (Eq. 6) of ``b = [r b_s, b_t]``, ``r`` from :meth:`_shape_weight`.
        ``b`` has zero mean over the training frames, so the PCA is of ``bᵀb`` about zero."""
        r = self._shape_weight()
        b = np.hstack([r * shape_params, tex_params])
        evals, q = np.linalg.eigh(b.T @ b / (len(b) - 1))
        order = np.argsort(evals)[::-1]
        evals, q = np.clip(evals[order], 0, None), q[:, order]
        rank = int((evals > evals[0] * 1e-12).sum()) if evals[0] > 0 else 1
        if self.n_appearance is None:
            k = len(evals)  # no truncation: Q square and orthogonal, reconstruction exact
        else:
            k = _resolve_count(self.n_appearance, self.appearance_energy, evals[:rank], float(evals.sum()))
        idx = np.abs(q).argmax(axis=0)
        q = q * np.where(q[idx, np.arange(q.shape[1])] < 0, -1.0, 1.0)
        self.shape_weight_ = r
        self.appearance_components_ = q[:, :k]
        self.appearance_variances_ = evals[:k]

    # ------------------------------------------------------------------ derived

    @property
    def n_shape_(self) -> int:
        return int(self.shape_components_.shape[1])

    @property
    def n_texture_(self) -> int:
        return int(self.texture_components_.shape[1])

    @property
    def n_appearance_(self) -> int:
        return int(self.appearance_components_.shape[1])

    @property
    def n_pixels_(self) -> int:
        return int(self.warp_.n_pixels)

    @property
    def Q_s(self) -> np.ndarray:
        """Shape rows of the appearance matrix ``(n_s, n_a)`` (Eq. 7)."""
        return self.appearance_components_[: self.n_shape_]

    @property
    def Q_t(self) -> np.ndarray:
        """Texture rows of the appearance matrix ``(n_t, n_a)`` (Eq. 8)."""
        return self.appearance_components_[self.n_shape_:]

    def _shape_mean_vec(self) -> np.ndarray:
        return self.mean_shape_.reshape(-1)

    def _shape_problem(self) -> str | None:
        """What is wrong with the shapes of a loaded model's arrays (None when they fit together):
        ``mean_shape_ (N, 2)``, ``shape_components_ (2N, n_s)``, ``shape_variances_ (n_s,)``,
        ``texture_components_ (P, n_t)`` with ``texture_mean_ (P,)``, ``texture_variances_ (n_t,)``,
        ``appearance_components_ (n_s + n_t, n_a)``, ``appearance_variances_ (n_a,)``,
        ``triangles_ (M, 3)`` indexing the N points."""
        ms, sc, sv = self.mean_shape_, self.shape_components_, self.shape_variances_
        tm, tc, tv = self.texture_mean_, self.texture_components_, self.texture_variances_
        ac, av, tri = self.appearance_components_, self.appearance_variances_, self.triangles_
        if ms.ndim != 2 or ms.shape[1] != 2:
            return f"mean_shape has shape {ms.shape}, expected (N, 2)"
        if sc.ndim != 2 or sc.shape[0] != ms.size:
            return f"shape_components has shape {sc.shape}, expected ({ms.size}, n_s)"
        if sv.shape != (sc.shape[1],):
            return f"shape_variances has shape {sv.shape}, expected ({sc.shape[1]},)"
        if tm.ndim != 1 or tc.ndim != 2 or tc.shape[0] != tm.size:
            return f"texture_components {tc.shape} does not match texture_mean {tm.shape}"
        if tv.shape != (tc.shape[1],):
            return f"texture_variances has shape {tv.shape}, expected ({tc.shape[1]},)"
        if ac.ndim != 2 or ac.shape[0] != sc.shape[1] + tc.shape[1]:
            return f"appearance_components has shape {ac.shape}, expected ({sc.shape[1] + tc.shape[1]}, n_a)"
        if av.shape != (ac.shape[1],):
            return f"appearance_variances has shape {av.shape}, expected ({ac.shape[1]},)"
        if tri.ndim != 2 or tri.shape[1] != 3 or (tri.size and (tri.min() < 0 or tri.max() >= len(ms))):
            return f"triangles {tri.shape} do not index the {len(ms)} mean-shape points"
        for name in ("model_indices_", "pose_indices_"):
            idx = getattr(self, name)
            if idx.ndim != 1 or (idx.size and (idx.min() < 0 or idx.max() >= self.scheme_.n_points)):
                return f"{name[:-1]} do not index the {self.scheme_.n_points} landmarks"
        if len(self.model_indices_) != len(ms):
            return f"{len(self.model_indices_)} model_indices for {len(ms)} mean-shape points"
        return None

    def _prepare(self) -> None:
        """Cache float32 copies for fast projection: ``t Pt - t̄ Pt``."""
        self._tex_mean32 = self.texture_mean_.astype(np.float32)
        self._tex_offset = (self._tex_mean32 @ self.texture_components_).astype(np.float64)

    def _require_fitted(self):
        if not hasattr(self, "appearance_components_"):
            raise AAMError("this AAM is not built yet: call fit()/build() or AAM.load()")

    # ------------------------------------------------------------------ projection

    def pose(self, landmarks) -> Similarity:
        """The similarity mapping a frame (its full landmarks ``(68, 2)``) to the normalised frame:
        least-squares alignment of its stable points to ``reference_pose_points_``."""
        self._require_fitted()
        lm = validate_landmarks(landmarks, n_points=self.scheme_.n_points, where="pose")
        return similarity_align(lm[self.pose_indices_], self.reference_pose_points_)

    def normalised_shape(self, landmarks) -> np.ndarray:
        """Lower-face points ``(N, 2)`` of ``landmarks (68, 2)`` in the normalised frame."""
        return self.pose(landmarks).apply(np.asarray(landmarks, dtype=np.float64)[self.model_indices_])

    def shape_params(self, landmarks) -> np.ndarray:
        """``b_s = P_sᵀ (s - s̄)`` (Eq. 3) for one frame's full landmarks -> ``(n_s,)``."""
        s = self.normalised_shape(landmarks).reshape(-1)
        return (s - self._shape_mean_vec()) @ self.shape_components_

    def sample_texture(self, image, landmarks) -> np.ndarray:
        """The shape-free texture ``(P, 3)`` uint8 of ``image`` (RGB) under ``landmarks (68, 2)``."""
        self._require_fitted()
        img = _check_image(image, "image")
        lm = validate_landmarks(landmarks, n_points=self.scheme_.n_points, image_size=img.shape[:2],
                                where="landmarks", margin=self.max_outside)
        return self.warp_.sample(img, lm[self.model_indices_])

    def normalise_texture(self, texture) -> np.ndarray:
        """The photometric normalisation applied before the texture model: ``(..., P, 3)`` ->
        float32, ``(t - μ) σ̄ / σ + μ̄`` per channel (``photometric="channel"``), else unchanged."""
        t = np.asarray(texture, dtype=np.float32)
        if getattr(self, "photometric", "none") == "none":
            return t
        mu = t.mean(axis=-2, keepdims=True)
        sd = np.maximum(t.std(axis=-2, keepdims=True), 1e-3)
        return ((t - mu) * (self.photometric_std_.astype(np.float32) / sd)
                + self.photometric_mean_.astype(np.float32))

    def texture_params(self, image, landmarks) -> np.ndarray:
        """``b_t = P_tᵀ (t - t̄)`` (Eq. 5) of the (normalised) texture -> ``(n_t,)``."""
        t = self.normalise_texture(self.sample_texture(image, landmarks)).reshape(-1)
        return (t @ self.texture_components_).astype(np.float64) - self._tex_offset

    def appearance_from_params(self, b_s, b_t) -> np.ndarray:
        """``c = Qᵀ [r b_s; b_t]`` (Eq. 6) -> ``(..., n_a)``."""
        b = np.concatenate([self.shape_weight_ * np.asarray(b_s, np.float64), np.asarray(b_t, np.float64)], axis=-1)
        return b @ self.appearance_components_

    def params_from_appearance(self, v) -> tuple[np.ndarray, np.ndarray]:
        """``(b_s, b_t) = (W_s⁻¹ Q_s c, Q_t c)`` -> ``((..., n_s), (..., n_t))``."""
        v = np.asarray(v, dtype=np.float64)
        if v.shape[-1] != self.n_appearance_:
            raise AAMError(f"appearance vectors have {self.n_appearance_} entries, got shape {v.shape}")
        return v @ self.Q_s.T / self.shape_weight_, v @ self.Q_t.T

    def project(self, image, landmarks, shape_landmarks=None) -> np.ndarray:
        """The appearance vector ``v (n_a,)`` of one RGB frame with its full landmarks ``(68, 2)``
        (and, for a ``pose_mode_ == "3d"`` model, its frontal points ``shape_landmarks (68, 2)``)."""
        shape_lm = self._shape_landmarks(landmarks if shape_landmarks is None else shape_landmarks, shape_landmarks)
        return self.appearance_from_params(self.shape_params(shape_lm), self.texture_params(image, landmarks))

    def _shape_landmarks(self, landmarks, shape_landmarks):
        """The points the shape is taken from; a 3D-pose model refuses to go without frontal ones."""
        if getattr(self, "pose_mode_", "2d") == "3d" and shape_landmarks is None:
            raise AAMError("this AAM's shapes are 3D-pose normalised: give the frames' frontal points "
                           "(shape_landmarks; a corpus ingested with --tracker mediapipe --pose 3d has them)")
        return landmarks

    def project_sequence(self, frames: Iterable, landmarks, chunk: int | None = None,
                         shape_landmarks=None) -> np.ndarray:
        """Appearance vectors ``V (T, n_a)`` of a frame stream and landmarks ``(T, 68, 2)``;
        textures are projected in chunks of frames (one matrix product per chunk).
        ``shape_landmarks (T, 68, 2)``: the frontal points (required by a 3D-pose model, see :meth:`fit`)."""
        self._require_fitted()
        lm = self._check_landmarks(landmarks)
        slm = self._check_landmarks(self._shape_landmarks(lm, shape_landmarks) if shape_landmarks is None
                                    else shape_landmarks)
        if len(slm) != len(lm):
            raise LandmarkError(f"{len(slm)} frames of shape landmarks for {len(lm)} frames of landmarks")
        chunk = int(chunk or self.chunk)
        T = len(lm)
        out = np.empty((T, self.n_appearance_))
        lower = self.model_indices_
        shapes = self._aligned_shapes(slm).reshape(T, -1)
        bs = (shapes - self._shape_mean_vec()) @ self.shape_components_
        start = 0
        batch: list = []
        t = -1
        raw = self.warp_.batch_buffer(chunk)                               # reused buffers: large fresh
        tex32 = np.empty((chunk, self.warp_.n_pixels, 3), np.float32)      # allocations cost page faults

        def flush():
            k = len(batch)
            tex = self.warp_.sample_batch(batch, lm[start:start + k, lower], out=raw)
            np.copyto(tex32[:k], tex)
            t32 = self.normalise_texture(tex32[:k]) if self.photometric != "none" else tex32[:k]
            out[start:start + k] = self.appearance_from_params(bs[start:start + k], self._tex_batch(t32))
            batch.clear()
            return start + k

        for t, img in enumerate(frames):
            if t >= T:
                raise AAMError(f"the video has more frames than the {T} landmark frames")
            img = _check_image(img, f"frame {t}")
            validate_landmarks(lm[t], image_size=img.shape[:2], where=f"frame {t}", margin=self.max_outside)
            batch.append(img)
            if len(batch) == chunk:
                start = flush()
        if batch:
            start = flush()
        if t + 1 != T:
            raise AAMError(f"the video has {t + 1} frames but there are {T} landmark frames")
        return out

    def _tex_batch(self, textures32: np.ndarray) -> np.ndarray:
        t = textures32.reshape(len(textures32), -1)
        return (t @ self.texture_components_).astype(np.float64) - self._tex_offset

    # ------------------------------------------------------------------ reconstruction

    def reconstruct_shape(self, b_s) -> np.ndarray:
        """``s = s̄ + P_s b_s`` (Eq. 1): ``(n_s,)`` -> ``(N, 2)``, or ``(T, n_s)`` -> ``(T, N, 2)``,
        in the normalised frame."""
        b = np.asarray(b_s, np.float64)
        s = self._shape_mean_vec() + b @ self.shape_components_.T
        return s.reshape(b.shape[:-1] + (-1, 2))

    def reconstruct_texture(self, b_t) -> np.ndarray:
        """``t = t̄ + P_t b_t`` (Eq. 4): ``(n_t,)`` -> ``(P, 3)``, or ``(T, n_t)`` -> ``(T, P, 3)``;
        float RGB, not clipped."""
        b = np.asarray(b_t, np.float64)
        if b.ndim == 1:
            t = self.texture_mean_ + self.texture_components_.astype(np.float64) @ b
        else:  # batches: one float32 matrix product
            t = self._tex_mean32 + b.astype(np.float32) @ self.texture_components_.T
        return t.reshape(b.shape[:-1] + (-1, 3))

    def reconstruct(self, v) -> tuple[np.ndarray, np.ndarray]:
        """Eqs. 7–8: appearance vector ``v (n_a,)`` -> ``(shape (N, 2) in the normalised frame,
        texture (P, 3) float RGB on the reference pixels)``; ``V (T, n_a)`` gives
        ``((T, N, 2), (T, P, 3))`` (the texture batch in float32)."""
        b_s, b_t = self.params_from_appearance(v)
        return self.reconstruct_shape(b_s), self.reconstruct_texture(b_t)

    def texture_image(self, texture) -> tuple[np.ndarray, np.ndarray]:
        """A texture ``(P, 3)`` as the reference image ``(H_ref, W_ref, 3)`` uint8 (clipped, rounded)
        and its mask ``(H_ref, W_ref)`` bool; pixel ``(x, y)`` of it is normalised-frame point (x, y)."""
        tex = np.clip(np.rint(np.asarray(texture, np.float64).reshape(-1, 3)), 0, 255).astype(np.uint8)
        return self.warp_.to_image(tex), self.warp_.mask_.copy()

    def instance_image(self, v) -> tuple[np.ndarray, np.ndarray]:
        """The model instance of ``v``: its texture warped from the mean shape onto its own shape,
        in the reference frame -> ``(image (H_ref, W_ref, 3) uint8, mask)``."""
        shape, tex = self.reconstruct(v)
        img, ref_mask = self.texture_image(tex)
        # extend the texture a few pixels past its mask so bilinear sampling at the border
        # does not mix in the black background
        ring = cv2.dilate(ref_mask.astype(np.uint8), np.ones((5, 5), np.uint8)) & ~ref_mask.astype(np.uint8) & 1
        img = cv2.inpaint(img, ring.astype(np.uint8), 2, cv2.INPAINT_TELEA)
        # exact mask: the raster one may reach a pixel past the reference texture's own mask
        mx, my, mask = warp_maps(self.mean_shape_, shape, self.triangles_, self.reference_size_, exact=True)
        out = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        out[~mask] = 0
        return out, mask

    # ------------------------------------------------------------------ files

    def save(self, path) -> None:
        """Write the model as ``.npz`` + JSON metadata (format ``talkinghead.aam`` v1, no pickle)."""
        self._require_fitted()
        arrays = {
            "reference_pose_points": self.reference_pose_points_,
            "mean_shape": self.mean_shape_,
            "shape_components": self.shape_components_,
            "shape_variances": self.shape_variances_,
            "triangles": self.triangles_,
            "texture_mean": self.texture_mean_,
            "texture_components": self.texture_components_,
            "texture_variances": self.texture_variances_,
            "appearance_components": self.appearance_components_,
            "appearance_variances": self.appearance_variances_,
            "model_indices": self.model_indices_,
            "pose_indices": self.pose_indices_,
        }
        if self.photometric != "none":
            arrays["photometric_mean"] = self.photometric_mean_
            arrays["photometric_std"] = self.photometric_std_
        meta = {
            "format": FORMAT,
            "version": VERSION,
            "scheme": self.scheme_.to_dict(),
            "model_group": self.model_group,
            "pose_group": self.pose_group,
            "reference_size": list(self.reference_size_),
            "shape_weight": self.shape_weight_,
            "shape_total_variance": self.shape_total_variance_,
            "texture_total_variance": self.texture_total_variance_,
            "n_frames": self.n_frames_,
            "pose": getattr(self, "pose_mode_", "2d"),
            "texture_layout": "reference pixels in row-major order of the mask, RGB, pixel-major",
            "shape_layout": "x0, y0, x1, y1, ... of the model points in the normalised frame",
            "texture_info": getattr(self, "texture_info_", {}),
            "params": {k: getattr(self, k) for k in ("n_shape", "n_texture", "n_appearance", "shape_energy",
                                                     "texture_energy", "appearance_energy", "margin", "scale",
                                                     "photometric", "texture_method", "seed", "max_outside",
                                                     "shape_weight")},
        }
        save_npz(path, arrays, meta)

    @classmethod
    def load(cls, path) -> "AAM":
        """Read a model written by :meth:`save` (refuses other formats and versions)."""
        arrays, meta = load_npz(path, FORMAT, (VERSION,))
        from talkinghead.errors import ModelFileError

        try:
            scheme = LandmarkScheme.from_dict(meta["scheme"])
            params = dict(meta.get("params", {}))
            self = cls(scheme=scheme, model_group=meta["model_group"], pose_group=meta["pose_group"], **params)
            self.scheme_ = scheme
            self.model_indices_ = arrays["model_indices"].astype(np.int64)
            self.pose_indices_ = arrays["pose_indices"].astype(np.int64)
            self.reference_pose_points_ = arrays["reference_pose_points"]
            self.mean_shape_ = arrays["mean_shape"]
            self.shape_components_ = arrays["shape_components"]
            self.shape_variances_ = arrays["shape_variances"]
            self.triangles_ = arrays["triangles"].astype(np.int64)
            self.texture_mean_ = arrays["texture_mean"]
            self.texture_components_ = arrays["texture_components"].astype(np.float32)
            self.texture_variances_ = arrays["texture_variances"]
            self.appearance_components_ = arrays["appearance_components"]
            self.appearance_variances_ = arrays["appearance_variances"]
            self.reference_size_ = tuple(int(v) for v in meta["reference_size"])
            self.shape_weight_ = float(meta["shape_weight"])
            self.shape_total_variance_ = float(meta["shape_total_variance"])
            self.texture_total_variance_ = float(meta["texture_total_variance"])
            self.n_frames_ = int(meta["n_frames"])
            self.pose_mode_ = str(meta.get("pose", "2d"))
            self.texture_info_ = meta.get("texture_info", {})
            if self.photometric != "none":
                self.photometric_mean_ = arrays["photometric_mean"]
                self.photometric_std_ = arrays["photometric_std"]
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"incomplete AAM file (missing or bad {exc})", path) from exc
        problem = self._shape_problem()
        if problem:
            raise ModelFileError(f"inconsistent AAM file: {problem}", path)
        try:
            self.warp_ = PiecewiseAffineWarp(self.mean_shape_, self.triangles_, self.reference_size_)
        except (ValueError, IndexError, TypeError) as exc:
            raise ModelFileError(f"inconsistent AAM file: its mesh cannot be built ({exc})", path) from exc
        if 3 * self.warp_.n_pixels != len(self.texture_mean_):
            raise ModelFileError("texture size does not match the stored mesh", path)
        self._prepare()
        return self


def _align_batch_to(src_pts: np.ndarray, target: np.ndarray, carry: np.ndarray) -> np.ndarray:
    """Align each ``src_pts[k] (n, 2)`` to ``target (n, 2)`` by a similarity and apply the same
    transform to ``carry[k] (N, 2)`` -> ``(K, N, 2)`` (vectorised Umeyama via complex numbers)."""
    mu = src_pts.mean(axis=1, keepdims=True)
    xc = src_pts - mu
    zx = xc[..., 0] + 1j * xc[..., 1]
    tmu = target.mean(axis=0)
    tc = target - tmu
    zt = tc[:, 0] + 1j * tc[:, 1]
    denom = (np.abs(zx) ** 2).sum(axis=1)
    if (denom < 1e-12).any():
        k = int(np.flatnonzero(denom < 1e-12)[0])
        raise LandmarkError(f"shape {k} of {len(denom)}: pose points are coincident, cannot normalise pose")
    a = (np.conj(zx) * zt).sum(axis=1) / denom
    cc = carry - mu
    z = a[:, None] * (cc[..., 0] + 1j * cc[..., 1])
    return np.stack([z.real, z.imag], axis=-1) + tmu


def _channel_stats(texture: np.ndarray) -> np.ndarray:
    """Per-channel mean and standard deviation ``(2, 3)`` of a texture ``(P, 3)`` (std >= 1e-3)."""
    t = texture.astype(np.float64)
    return np.stack([t.mean(axis=0), np.maximum(t.std(axis=0), 1e-3)])


def _check_image(img, where: str) -> np.ndarray:
    a = np.asarray(img)
    if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8:
        raise AAMError(f"{where}: expected an RGB uint8 image (H, W, 3), got {a.dtype} {a.shape}")
    return a
