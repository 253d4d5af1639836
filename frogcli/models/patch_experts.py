"""HOG patch experts: one regularised logistic classifier per landmark, and its response maps.

A patch descriptor is the ``patch_cells x patch_cells`` dense-HOG cells (``cell`` pixels apart)
centred on a point. The response map of a landmark is the classifier's probability of
"aligned" at ``window x window`` positions ``step`` pixels apart around the landmark. Because
the classifier is linear, the map is a correlation of the HOG region with the weights: one
gather of the region per landmark (all landmarks at once) and one small tensor contraction
per kernel tap, no Python loop over pixels or positions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frogcli.errors import ConfigError, NotFittedError


@dataclass(frozen=True)
class PatchGeometry:
    """Layout of descriptors and response maps (pixels of the reference frame).

    Attributes
    ----------
    cell : int
        HOG cell side and spacing of descriptor cells, pixels.
    n_bins : int
        HOG orientation bins.
    patch_cells : int
        Cells per side of a descriptor (odd).
    window : int
        Positions per side of a response map (odd).
    step : int
        Pixels between response-map positions (``cell`` must be a multiple).
    """

    cell: int = 4
    n_bins: int = 9
    patch_cells: int = 5
    window: int = 11
    step: int = 2

    def __post_init__(self) -> None:
        if self.cell % self.step or self.patch_cells % 2 == 0 or self.window % 2 == 0:
            raise ConfigError("experts: cell must be a multiple of step, patch_cells and "
                              f"window odd (got cell {self.cell}, step {self.step}, "
                              f"patch_cells {self.patch_cells}, window {self.window})")

    @property
    def tap(self) -> int:
        """Grid steps between descriptor cells."""
        return self.cell // self.step

    @property
    def region(self) -> int:
        """Grid positions per side of the region a response map reads."""
        return self.window + (self.patch_cells - 1) * self.tap

    @property
    def dim(self) -> int:
        """Descriptor length."""
        return self.patch_cells * self.patch_cells * self.n_bins

    def offsets(self) -> np.ndarray:
        """(window * window, 2) (dx, dy) pixel offsets of the response positions, row-major."""
        r = (np.arange(self.window) - self.window // 2) * self.step
        dy, dx = np.meshgrid(r, r, indexing="ij")
        return np.stack([dx.ravel(), dy.ravel()], axis=1).astype(np.float64)


def gather_regions(fmap: np.ndarray, points: np.ndarray, geometry: PatchGeometry) -> np.ndarray:
    """The HOG region around each point, sampled every ``step`` pixels.

    Parameters
    ----------
    fmap : (H, W, C) float32
        Dense HOG map.
    points : (L, 2) float
        (x, y) pixels; each is rounded to the nearest pixel.
    geometry : PatchGeometry

    Returns
    -------
    (L, G, G, C) float32
        ``G = geometry.region``; positions outside the map repeat the border.
    """
    h, w = fmap.shape[:2]
    half = (geometry.region - 1) // 2
    step = geometry.step
    centre = np.rint(points).astype(np.int64)
    lo = centre - half * step
    span = (geometry.region - 1) * step
    if lo.min() >= 0 and (lo[:, 0] + span).max() < w and (lo[:, 1] + span).max() < h:
        # all inside: strided slices (a loop over landmarks, not pixels) beat fancy indexing
        return np.stack([fmap[y:y + span + 1:step, x:x + span + 1:step] for x, y in lo])
    grid = (np.arange(geometry.region) - half) * step
    xs = np.clip(centre[:, 0, None] + grid, 0, w - 1)
    ys = np.clip(centre[:, 1, None] + grid, 0, h - 1)
    return fmap[ys[:, :, None], xs[:, None, :]]


def point_descriptors(fmap: np.ndarray, points: np.ndarray, geometry: PatchGeometry
                      ) -> np.ndarray:
    """The descriptor centred on each point (rounded): ``patch_cells x patch_cells`` cells
    ``cell`` pixels apart, the layout the patch experts classify.

    Parameters
    ----------
    fmap : (H, W, C) float32
    points : (L, 2) float
    geometry : PatchGeometry

    Returns
    -------
    (L, dim) float32
    """
    g = PatchGeometry(cell=geometry.cell, n_bins=geometry.n_bins,
                      patch_cells=geometry.patch_cells, window=1, step=geometry.cell)
    return gather_regions(fmap, points, g).reshape(len(points), -1)


def mirrored_descriptors(fmap: np.ndarray, points: np.ndarray, geometry: PatchGeometry
                         ) -> np.ndarray:
    """:func:`point_descriptors` of the horizontally mirrored image's dense HOG map, read
    from the map ``fmap`` of the image itself (no second HOG pass).

    A mirror takes column ``u`` to ``W - 1 - u`` and reverses the horizontal gradient, so an
    unsigned orientation ``a`` becomes ``pi - a`` (bin ``k`` becomes bin ``-k mod n_bins``);
    and a cell of even side is not centred on its pixel (its box sum reaches one pixel
    further left than right), so the mirrored image's cell at ``u`` is the image's at
    ``W - u`` (at ``W - 1 - u`` for cells of odd side). Away from the borders (which the
    map reflects) this equals ``point_descriptors(hog_map(image[:, ::-1]), points,
    geometry)`` to float rounding.

    Parameters
    ----------
    fmap : (H, W, C) float32
        Dense HOG map (:func:`frogcli.features.hog_maps.hog_map`) of the unmirrored image.
    points : (L, 2) float
        (x, y) pixels in the mirrored image; each is rounded to the nearest pixel.
    geometry : PatchGeometry

    Returns
    -------
    (L, dim) float32
    """
    width, n_bins = fmap.shape[1], fmap.shape[2]
    read = np.rint(np.asarray(points, np.float64))
    read[:, 0] = width - 1 + (1 - geometry.cell % 2) - read[:, 0]
    cells = point_descriptors(fmap, read, geometry).reshape(
        len(read), geometry.patch_cells, geometry.patch_cells, n_bins)
    return cells[:, :, ::-1][..., -np.arange(n_bins) % n_bins].reshape(len(read), -1)


class SampledMap:
    """A dense HOG map and its copies subsampled every ``step`` pixels (one per phase, built
    on first use), for the many region gathers of one face: a region then reads contiguous
    rows of one copy instead of a strided slice of the map. The copies are channel-first, so
    the gathered regions come out in the layout :meth:`PatchExperts.logits` contracts (no
    transposed copy; 0.07 ms of about 0.8 ms per map). Same values as
    :func:`gather_regions`, which it falls back to for regions that leave the map.

    Parameters
    ----------
    fmap : (H, W, C) float32
    """

    def __init__(self, fmap: np.ndarray) -> None:
        self.fmap = fmap
        self._phases: dict[int, np.ndarray] = {}

    def _phase_maps(self, step: int) -> np.ndarray:
        """(C, step * step * Hs * Ws): the copy of phase (py, px) holds
        ``fmap[py::step, px::step]`` channel by channel, zero-padded to
        ``Hs = ceil(H / step)`` rows and ``Ws`` columns (the padding is never read:
        in-bounds regions stay inside)."""
        if step not in self._phases:
            h, w, c = self.fmap.shape
            hs, ws = -(-h // step), -(-w // step)
            out = np.zeros((c, step, step, hs, ws), self.fmap.dtype)
            for py in range(step):
                for px in range(step):
                    sub = self.fmap[py::step, px::step]
                    out[:, py, px, :sub.shape[0], :sub.shape[1]] = sub.transpose(2, 0, 1)
            self._phases[step] = out.reshape(c, -1)
        return self._phases[step]

    def regions(self, points: np.ndarray, geometry: PatchGeometry) -> np.ndarray:
        """:func:`gather_regions` of this map, ``(L, G, G, C)`` float32 (a view of a
        channel-first array when the regions stay inside the map)."""
        h, w, c = self.fmap.shape
        step, size = geometry.step, geometry.region
        lo = np.rint(points).astype(np.int64) - (size - 1) // 2 * step
        span = (size - 1) * step
        if lo.min() < 0 or (lo[:, 0] + span).max() >= w or (lo[:, 1] + span).max() >= h:
            return gather_regions(self.fmap, points, geometry)
        flat = self._phase_maps(step)
        hs, ws = -(-h // step), -(-w // step)
        first, phase = np.divmod(lo, step)  # (L, 2) (x, y): first row / column of the copy
        start = ((phase[:, 1] * step + phase[:, 0]) * hs + first[:, 1]) * ws + first[:, 0]
        grid = np.arange(size)
        rows = start[:, None, None] + grid[None, :, None] * ws + grid[None, None, :]
        gathered = np.take(flat, rows.ravel(), axis=1).reshape(c, len(points), size, size)
        return gathered.transpose(1, 2, 3, 0)


def descriptors_at(regions: np.ndarray, positions: np.ndarray,
                   geometry: PatchGeometry) -> np.ndarray:
    """Descriptors at response-map positions of each region.

    Parameters
    ----------
    regions : (L, G, G, C) float32
    positions : (L, K) int
        Row-major index into the ``window x window`` map, per landmark.
    geometry : PatchGeometry

    Returns
    -------
    (L, K, dim) float32
    """
    rows, cols = np.divmod(np.asarray(positions), geometry.window)
    taps = np.arange(geometry.patch_cells) * geometry.tap
    yy = rows[:, :, None, None] + taps[None, None, :, None]
    xx = cols[:, :, None, None] + taps[None, None, None, :]
    lm = np.arange(regions.shape[0])[:, None, None, None]
    out = regions[lm, yy, xx]  # (L, K, P, P, C)
    return out.reshape(*out.shape[:2], -1)


class PatchExperts:
    """Linear (logistic) patch experts for L landmarks.

    Parameters
    ----------
    geometry : PatchGeometry
    C : float
        Inverse L2 regularisation strength of the logistic regression.

    Attributes
    ----------
    weights_ : (L, P, P, n_bins) float32
    bias_ : (L,) float32
    """

    def __init__(self, geometry: PatchGeometry | None = None, C: float = 0.1) -> None:
        self.geometry = geometry or PatchGeometry()
        self.C = C

    def fit(self, positives: np.ndarray, negatives: np.ndarray) -> PatchExperts:
        """Train one classifier per landmark.

        Parameters
        ----------
        positives : (n, L, dim) float
            Descriptors at the true landmarks.
        negatives : (m, L, dim) float
            Descriptors at misaligned positions.

        Returns
        -------
        self
        """
        from sklearn.linear_model import LogisticRegression

        g = self.geometry
        n_landmarks = positives.shape[1]
        weights = np.zeros((n_landmarks, g.dim), np.float32)
        bias = np.zeros(n_landmarks, np.float32)
        y = np.concatenate([np.ones(len(positives)), np.zeros(len(negatives))])
        for lm in range(n_landmarks):
            X = np.concatenate([positives[:, lm], negatives[:, lm]]).astype(np.float64)
            clf = LogisticRegression(C=self.C, max_iter=300, class_weight="balanced")
            clf.fit(X, y)
            weights[lm] = clf.coef_[0]
            bias[lm] = clf.intercept_[0]
        self.weights_ = weights.reshape(n_landmarks, g.patch_cells, g.patch_cells, g.n_bins)
        self.bias_ = bias
        return self

    def _check(self) -> None:
        if not hasattr(self, "weights_"):
            raise NotFittedError("PatchExperts used before fit or from_arrays")

    def logits(self, regions: np.ndarray) -> np.ndarray:
        """Classifier scores over the response window.

        Parameters
        ----------
        regions : (L, G, G, C) float32
            From :func:`gather_regions`.

        Returns
        -------
        (L, window, window) float32
            Log-odds of "aligned" at each position.
        """
        self._check()
        g = self.geometry
        n_lm, size = regions.shape[0], regions.shape[1]
        taps = g.patch_cells * g.patch_cells
        # contract the channels for every tap at every region position (one batched matmul,
        # taps first so that each tap's map is contiguous), then add the shifted tap maps
        kernel = self.weights_.reshape(n_lm, taps, g.n_bins)
        flat = regions.reshape(n_lm, size * size, g.n_bins).transpose(0, 2, 1)
        if flat.strides[2] != flat.itemsize:  # not from SampledMap: rows must be contiguous
            flat = np.ascontiguousarray(flat)
        z = np.matmul(kernel, flat).reshape(n_lm, g.patch_cells, g.patch_cells, size, size)
        out = np.repeat(self.bias_[:, None, None], g.window, axis=1).repeat(g.window, axis=2)
        for i in range(g.patch_cells):
            for j in range(g.patch_cells):
                out += z[:, i, j, i * g.tap: i * g.tap + g.window, j * g.tap: j * g.tap + g.window]
        return out

    def responses(self, regions: np.ndarray) -> np.ndarray:
        """Response maps: probability of "aligned", (L, window, window) float32 in (0, 1)."""
        return _sigmoid(self.logits(regions))

    def centre_response(self, regions: np.ndarray) -> np.ndarray:
        """Probability of "aligned" at the region centres only, (L,) float32."""
        self._check()
        g = self.geometry
        centre = np.full((len(regions), 1), (g.window * g.window) // 2)
        desc = descriptors_at(regions, centre, g)[:, 0]
        return _sigmoid(np.einsum("lc,lc->l", desc, self.weights_.reshape(len(desc), -1))
                        + self.bias_)

    def with_geometry(self, geometry: PatchGeometry) -> PatchExperts:
        """The same classifiers reading maps of another geometry (same cell, bins and patch;
        e.g. a finer step), sharing the weight arrays."""
        g = self.geometry
        if (geometry.cell, geometry.n_bins, geometry.patch_cells) != (g.cell, g.n_bins,
                                                                      g.patch_cells):
            raise ConfigError("experts: another geometry must keep cell, n_bins and "
                              "patch_cells")
        self._check()
        other = PatchExperts(geometry, self.C)
        other.weights_, other.bias_ = self.weights_, self.bias_
        return other

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """Named arrays for an artefact."""
        self._check()
        return {f"{prefix}weights": self.weights_, f"{prefix}bias": self.bias_}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str,
                    geometry: PatchGeometry) -> PatchExperts:
        """Inverse of :meth:`to_arrays`."""
        experts = cls(geometry)
        experts.weights_ = np.asarray(arrays[f"{prefix}weights"], np.float32)
        experts.bias_ = np.asarray(arrays[f"{prefix}bias"], np.float32)
        return experts


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return (1.0 / (1.0 + np.exp(-np.clip(x, -30, 30)))).astype(np.float32)
