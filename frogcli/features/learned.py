"""Learned features: a dictionary of colour patches learnt without labels.

Coates, Lee & Ng (AISTATS 2011), "An analysis of single-layer networks in unsupervised
feature learning": small colour patches, each normalised for brightness and contrast and
ZCA-whitened, are clustered by k-means; a window is encoded by the "triangle" activation of
every patch position against every centroid, ``f_k = max(0, mean_j(d_j) - d_k)`` with ``d``
the distances to the centroids, sum-pooled over a grid of regions. The network has one layer
and its filters come from the data, not from a gradient recipe: on the VIPeR orientation
crops its codes see what HOG misses (5-fold CV by person: the orientation term's mean error
16.5° → 14.3° with both; see ``frogcli.models.experts``).

The codes are returned as the square roots of the pooled sums (a Hellinger map of the
activation mass, which a linear model reads better than the raw sums).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import cv2
import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from sklearn.cluster import MiniBatchKMeans

#: Windows encoded at once (bounds the memory of the activations: B × positions × K floats).
_CHUNK = 8


@dataclass(frozen=True)
class PatchDictionaryParams:
    """Layout of the learned features.

    Attributes
    ----------
    centroids : int
        Dictionary size K.
    patch : int
        Side of the square colour patches (px).
    width : int
        The box is read at this width (height twice it).
    box : (x0, y0, x1, y1) float
        The part of the window read, as fractions of its width and height (1:2 in pixels;
        the whole window by default).
    grids : tuple of (rows, cols)
        Pooling grids over the patch positions, each region's sums in the code (several grids
        pool the same activations: coarse rows and narrow columns, and the other way round).
    contrast_eps : float
        Added to a patch's variance (0..255 grey levels²) before its contrast is normalised:
        flat patches stay flat instead of amplifying noise.
    whiten_eps : float
        Added to the eigenvalues of the patch covariance in the ZCA whitening.
    samples : int
        Patches drawn to fit the whitening and the k-means.
    """

    centroids: int = 256
    patch: int = 6
    width: int = 48
    box: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)
    grids: tuple[tuple[int, int], ...] = ((4, 8),)
    contrast_eps: float = 10.0
    whiten_eps: float = 0.1
    samples: int = 200_000

    def __post_init__(self) -> None:
        if self.centroids < 2 or self.patch < 2 or not self.grids or \
                any(r < 1 or c < 1 for r, c in self.grids):
            raise ValueError("a patch dictionary needs >= 2 centroids, patches of >= 2 px and "
                             "pooling grids of >= 1 x 1")
        for rows, cols in self.grids:
            if self.width < self.patch + cols - 1 or 2 * self.width < self.patch + rows - 1:
                raise ValueError(f"windows {self.width}x{2 * self.width} px are too small for "
                                 f"{self.patch} px patches pooled on {rows}x{cols}")
        x0, y0, x1, y1 = self.box
        if not (0.0 <= x0 < x1 <= 1.0 and 0.0 <= y0 < y1 <= 1.0):
            raise ValueError(f"box {self.box}: expected fractions 0 <= x0 < x1 <= 1, "
                             "0 <= y0 < y1 <= 1")

    @property
    def dims(self) -> int:
        """Length of one patch vector (3 colours × patch²)."""
        return 3 * self.patch * self.patch

    @property
    def n_features(self) -> int:
        """Length of a window's code."""
        return sum(r * c for r, c in self.grids) * self.centroids


class PatchDictionary:
    """A fitted patch dictionary: whitening and centroids (see the module docstring).

    Parameters
    ----------
    params : PatchDictionaryParams
    mean : (dims,) float32
        Mean of the normalised patches.
    whiten : (dims, dims) float32
        ZCA whitening matrix.
    centroids : (K, dims) float32
        k-means centroids of the whitened patches.
    """

    def __init__(self, params: PatchDictionaryParams, mean: np.ndarray, whiten: np.ndarray,
                 centroids: np.ndarray) -> None:
        d = params.dims
        if mean.shape != (d,) or whiten.shape != (d, d) or \
                centroids.shape != (params.centroids, d):
            raise ValueError(f"patch dictionary arrays of shapes {mean.shape}, {whiten.shape}, "
                             f"{centroids.shape} do not fit {params}")
        self.params = params
        self.mean = np.asarray(mean, np.float32)
        self.whiten = np.asarray(whiten, np.float32)
        self.centroids = np.asarray(centroids, np.float32)
        self._centroid_sq = (self.centroids.astype(np.float64) ** 2).sum(axis=1).astype(
            np.float32)
        self._centroids_t = np.ascontiguousarray(self.centroids.T)

    @property
    def n_features(self) -> int:
        """Length of a window's code."""
        return self.params.n_features

    # ---------------------------------------------------------------------------- fitting
    @classmethod
    def fit(cls, windows: np.ndarray, params: PatchDictionaryParams,
            seed: int = 0) -> PatchDictionary:
        """Learn the whitening and the centroids from patches of ``windows``.

        Parameters
        ----------
        windows : (N, H, W, 3) uint8
            BGR 1:2 windows (brought to ``params.width``).
        params : PatchDictionaryParams
        seed : int
            Seeds the patch draw and the k-means: same windows and seed, same dictionary.
        """
        if len(windows) == 0:
            raise ValueError("a patch dictionary needs windows to learn from")
        rng = np.random.default_rng(seed)
        images = _resized(windows, params.width, params.box)
        positions = _positions(images.shape[1:3], params.patch)
        per_window = max(1, -(-params.samples // len(images)))
        rows = []
        for image in images:
            chosen = rng.choice(positions, size=min(per_window, positions), replace=False)
            rows.append(_patches(image[None], params.patch)[chosen])
        x = _normalised(np.concatenate(rows), params.contrast_eps)
        mean = x.mean(axis=0)
        cov = np.cov((x - mean).astype(np.float64), rowvar=False)
        values, vectors = np.linalg.eigh(cov)
        whiten = (vectors / np.sqrt(np.maximum(values, 0.0) + params.whiten_eps)) @ vectors.T
        z = ((x - mean) @ whiten).astype(np.float32)
        km = MiniBatchKMeans(params.centroids, random_state=seed, batch_size=4096, n_init=3,
                             max_iter=200).fit(z)
        return cls(params, mean.astype(np.float32), whiten.astype(np.float32),
                   km.cluster_centers_.astype(np.float32))

    # --------------------------------------------------------------------------- encoding
    def encode(self, windows: np.ndarray) -> np.ndarray:
        """Codes ``(N, n_features)`` float32 of ``(N, H, W, 3)`` uint8 BGR windows: per grid,
        per pooling region (row-major) the K square roots of the summed activations.

        A window's patch positions are encoded a band of rows at a time, the bands cut at
        every grid's row boundaries: a band's activations stay in the cache while they are
        summed over its rows, and every region of every grid is a sum of band sums.
        """
        p = self.params
        # patch positions of a (2 * width) x width box, and the pooling geometry on them
        h, w = 2 * p.width - p.patch + 1, p.width - p.patch + 1
        grid_rows = [np.linspace(0, h, rows + 1).astype(int) for rows, _ in p.grids]
        edges = np.unique(np.concatenate(grid_rows))
        firsts = [np.searchsorted(edges, r[:-1]) for r in grid_rows]  # a region's bands
        grid_cols = [np.linspace(0, w, cols + 1).astype(int)[:-1] for _, cols in p.grids]
        bands = np.empty((len(edges) - 1, w, p.centroids), np.float32)
        out = np.empty((len(windows), p.n_features), np.float32)
        for start in range(0, len(windows), _CHUNK):
            images = _resized(windows[start:start + _CHUNK], p.width, p.box)
            for i, image in enumerate(images):
                for k, (y0, y1) in enumerate(pairwise(edges)):
                    act = self._activations(_patches(image[None, y0:y1 + p.patch - 1], p.patch))
                    bands[k] = act.reshape(y1 - y0, w, p.centroids).sum(axis=0)
                pooled = [np.add.reduceat(np.add.reduceat(bands, first, axis=0), cols, axis=1)
                          .ravel() for first, cols in zip(firsts, grid_cols, strict=True)]
                out[start + i] = np.sqrt(np.concatenate(pooled))
        return out

    def _activations(self, patches: np.ndarray) -> np.ndarray:
        """Triangle activations ``(P, K)`` float32 of raw patches ``(P, dims)``."""
        x = _normalised(patches, self.params.contrast_eps)
        x -= self.mean
        z = x @ self.whiten
        # squared distances |z|^2 - 2 z.c + |c|^2, then max(0, mean - distance), in place
        act = z @ self._centroids_t
        act *= -2.0
        act += np.einsum("ij,ij->i", z, z)[:, None]
        act += self._centroid_sq
        np.maximum(act, 0.0, out=act)
        np.sqrt(act, out=act)
        np.subtract(act.mean(axis=1, keepdims=True), act, out=act)
        np.maximum(act, 0.0, out=act)
        return act


def _resized(windows: np.ndarray, width: int,
             box: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)) -> np.ndarray:
    """The ``box`` of the windows as float32 ``(N, 2 * width, width, 3)`` (area resampling
    when the sizes differ)."""
    windows = np.asarray(windows)
    if windows.ndim != 4 or windows.shape[3] != 3:
        raise ValueError(f"expected (N, H, W, 3) BGR windows, got shape {windows.shape}")
    height_px, width_px = windows.shape[1:3]
    x0, y0, x1, y1 = box
    windows = windows[:, round(y0 * height_px):round(y1 * height_px),
                      round(x0 * width_px):round(x1 * width_px)]
    size = (width, 2 * width)
    if windows.shape[1:3] == (size[1], size[0]):
        return windows.astype(np.float32)
    return np.stack([cv2.resize(np.ascontiguousarray(w), size, interpolation=cv2.INTER_AREA)
                     for w in windows]).astype(np.float32)


def _positions(shape: tuple[int, int], patch: int) -> int:
    return (shape[0] - patch + 1) * (shape[1] - patch + 1)


def _patches(images: np.ndarray, patch: int) -> np.ndarray:
    """Every ``patch``² colour patch of ``(B, H, W, 3)`` images: ``(B * positions, dims)``,
    row-major over the positions, each patch as (colour, row, column)."""
    view = sliding_window_view(images, (patch, patch), axis=(1, 2))
    return view.reshape(-1, 3 * patch * patch)


def _normalised(x: np.ndarray, eps: float) -> np.ndarray:
    """Each row minus its mean, over the square root of its variance plus ``eps``."""
    x = x - x.mean(axis=1, keepdims=True)
    x /= np.sqrt(np.einsum("ij,ij->i", x, x)[:, None] / x.shape[1] + eps)
    return x
