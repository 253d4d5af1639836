"""The head-pose forest: discriminative random regression forests on depth patches.

Fanelli, Gall, Van Gool, *Real time head pose estimation with random regression forests*
(CVPR 2011) and *Real Time Head Pose Estimation from Consumer Depth Cameras* (DAGM 2011). A
tree sends a ``patch × patch`` depth patch down binary tests (mean depth of one rectangle
minus another's, see :mod:`frogcli.features.depth`) to a leaf that holds ``p(head)`` and,
for head patches, the mean and covariance of the offset from the patch centre's 3-D point to
the head centre (mm) and of the head's pitch, yaw, roll (degrees).

A forest is flat arrays shared by all trees (node ``i`` of any tree is row ``i``), so all
patches of a frame go through all trees together, one numpy step per tree level:

``rects`` (N, 8) int16 ``x1 y1 w1 h1 x2 y2 w2 h2`` (px, relative to the patch's corner);
``threshold`` (N,) float64 µm (a patch goes right when the test value is greater);
``left``/``right`` (N,) int32 children (-1 at a leaf); ``leaf`` (N,) int32 row in the leaf
arrays (-1 at a split); ``roots`` (T,); leaves ``p_head`` (L,), ``trace`` (L,) = trace of the
offset covariance (mm²), ``mean`` (L, 6) = offset x, y, z (mm), pitch, yaw, roll (deg),
``cov`` (L, 2, 3, 3) = offset (mm²) and angle (deg²) covariances (NaN when unknown, e.g. in
Fanelli's files), ``n_samples`` (L,). Files keep the floats as float32 (format version 2).

Training is :mod:`.grow`; its patches :mod:`.patches`; Fanelli's text trees :mod:`.fanelli`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from frogcli.errors import ArtefactError, DataError, NotFittedError
from frogcli.features.depth import DEPTH_SCALE, Integrals, corner_offsets
from frogcli.io.artefacts import Artefact, read_artefact, resolve_model_path, write_artefact
from frogcli.models.headpose.config import ForestConfig
from frogcli.models.headpose.fanelli import read_fanelli_trees
from frogcli.models.headpose.grow import grow_forest
from frogcli.models.headpose.patches import PatchSet, rect_pool

FOREST_FORMAT = "headpose-forest"
FOREST_FORMAT_VERSION = 2
DEFAULT_FILE = "headpose-default.h5"
_FIX = "retrain with frog train-headpose"
_FLOAT32 = ("nodes/threshold", "leaves/p_head", "leaves/trace", "leaves/mean", "leaves/cov")


class HeadPoseForest:
    """A forest of head-pose regression trees (fit / apply, HDF5 artefact, Fanelli's files).

    Parameters
    ----------
    config : ForestConfig
    """

    def __init__(self, config: ForestConfig | None = None) -> None:
        self.config = config or ForestConfig()

    # --- fitted state ---------------------------------------------------------------------

    def _check_fitted(self) -> None:
        if not hasattr(self, "roots_"):
            raise NotFittedError("the head-pose forest is not trained: call fit() or load()")

    @property
    def n_trees(self) -> int:
        """Number of trees."""
        self._check_fitted()
        return int(self.roots_.shape[0])

    @property
    def patch_size(self) -> tuple[int, int]:
        """``(width, height)`` of the patches (px)."""
        self._check_fitted()
        return self.patch_size_

    def _set_arrays(self, nodes: dict[str, np.ndarray], leaves: dict[str, np.ndarray],
                    roots: np.ndarray, patch_size: tuple[int, int]) -> HeadPoseForest:
        self.rects_ = np.asarray(nodes["rects"], np.int16).reshape(-1, 8)
        self.threshold_ = np.asarray(nodes["threshold"], np.float64)
        self.left_ = np.asarray(nodes["left"], np.int32)
        self.right_ = np.asarray(nodes["right"], np.int32)
        self.leaf_ = np.asarray(nodes["leaf"], np.int32)
        self.p_head_ = np.asarray(leaves["p_head"], np.float64)
        self.trace_ = np.asarray(leaves["trace"], np.float64)
        self.mean_ = np.asarray(leaves["mean"], np.float64).reshape(-1, 6)
        self.cov_ = np.asarray(leaves["cov"], np.float32).reshape(-1, 2, 3, 3)
        self.n_samples_ = np.asarray(leaves["n_samples"], np.int32)
        self.roots_ = np.asarray(roots, np.int32)
        self.patch_size_ = (int(patch_size[0]), int(patch_size[1]))
        # Children of a leaf point to itself, so traversal can run a fixed number of steps.
        idx = np.arange(self.left_.shape[0], dtype=np.int32)
        self._go_left = np.where(self.left_ < 0, idx, self.left_)
        self._go_right = np.where(self.right_ < 0, idx, self.right_)
        return self

    # --- inference ------------------------------------------------------------------------

    def apply(self, integrals: Integrals, y0: np.ndarray, x0: np.ndarray,
              source: np.ndarray | int = 0, trees: np.ndarray | None = None,
              table: np.ndarray | None = None) -> np.ndarray:
        """The leaf each patch reaches in each tree.

        Parameters
        ----------
        integrals : Integrals
            Of the depth image (or a stack, with ``source``).
        y0, x0 : (P,) int
            Top-left corners of the patches (px).
        source : int or (P,) int
            Image of the stack each patch is in.
        trees : (T',) int, optional
            Only these trees (default all).
        table : ndarray, optional
            ``lookup_table(integrals)``, when several calls share the integrals.

        Returns
        -------
        (P, T') int32 leaf rows (index ``p_head_``, ``mean_``, ...).
        """
        self._check_fitted()
        roots = self.roots_ if trees is None else self.roots_[np.asarray(trees)]
        y0 = np.asarray(y0, np.int64)
        x0 = np.asarray(x0, np.int64)
        h1, w1 = integrals.depth.shape[1], integrals.depth.shape[2]
        src = np.broadcast_to(np.asarray(source, np.int64), y0.shape)
        base = src * (h1 * w1) + y0 * w1 + x0
        offsets = self._offsets(w1)
        if table is None:
            table = self.lookup_table(integrals)
        flat = np.tile(roots, y0.shape[0])                    # patch-major, then tree
        pbase = np.repeat(base, roots.shape[0])
        active = np.flatnonzero(self.left_[flat] >= 0)
        while active.size:
            nodes = flat[active]
            idx = np.take(offsets, nodes, axis=0)
            idx += pbase[active][:, None]
            g = np.take(table, idx)
            s1 = g[:, 3] - g[:, 1] - g[:, 2] + g[:, 0]
            s2 = g[:, 7] - g[:, 5] - g[:, 6] + g[:, 4]
            values = DEPTH_SCALE * (s1.real / np.maximum(s1.imag, 1.0)
                                    - s2.real / np.maximum(s2.imag, 1.0))
            right = values > self.threshold_[nodes]
            nxt = np.where(right, self._go_right[nodes], self._go_left[nodes])
            flat[active] = nxt
            active = active[self.left_[nxt] >= 0]
        return self.leaf_[flat].reshape(y0.shape[0], roots.shape[0])

    @staticmethod
    def lookup_table(integrals: Integrals) -> np.ndarray:
        """Depth sums + 1j * valid counts, raveled: one gather gives both."""
        table = np.empty(integrals.depth.size, np.complex128)
        table.real = integrals.depth.reshape(-1)
        table.imag = integrals.count.reshape(-1)
        return table

    def _offsets(self, row_stride: int) -> np.ndarray:
        # Corner offsets of every node's tests for integral images of this row length,
        # computed once per image width.
        cached = getattr(self, "_offset_cache", None)
        if cached is None or cached[0] != row_stride:
            cached = (row_stride, corner_offsets(self.rects_, row_stride))
            self._offset_cache = cached
        return cached[1]

    # --- training -------------------------------------------------------------------------

    def fit(self, patches: PatchSet, progress: Callable[[int, int], None] | None = None,
            n_jobs: int = 1) -> HeadPoseForest:
        """Grow ``n_trees`` trees on ``patches``.

        Parameters
        ----------
        patches : PatchSet
        progress : callable, optional
            ``progress(done, total)`` in patches routed, summed over trees.
        n_jobs : int
            Trees grown at once, in worker processes (the same forest for any number).

        Raises
        ------
        DataError
            No head patch, or patches of another test pool than the config's.
        """
        cfg = self.config
        cfg.check()
        n = len(patches)
        if not np.array_equal(patches.rects, rect_pool(cfg)):
            raise DataError(f"the training patches hold the means of another test pool than "
                            f"forest.pool {cfg.pool}, patch {cfg.patch}, max_rect "
                            f"{cfg.max_rect}, seed {cfg.seed}: sample them with this config")
        if n == 0 or not patches.is_head.any():
            raise DataError(f"{n} training patches with no head patch: nothing to learn")
        start = time.perf_counter()
        trees = grow_forest(patches, cfg, n_jobs, progress)
        self.train_seconds_ = time.perf_counter() - start
        self.n_train_patches_ = n
        node_base = np.cumsum([0] + [t.left.size for t in trees[:-1]])
        leaf_base = np.cumsum([0] + [t.p_head.size for t in trees[:-1]])

        def shifted(name: str, base: np.ndarray) -> np.ndarray:
            return np.concatenate([np.where(getattr(t, name) >= 0, getattr(t, name) + b, -1)
                                   for t, b in zip(trees, base, strict=True)])

        def joined(name: str) -> np.ndarray:
            return np.concatenate([getattr(t, name) for t in trees])

        # the floats rounded as the file keeps them: a loaded forest is this forest
        f32 = {k: joined(k).astype(np.float32) for k in ("threshold", "p_head", "trace",
                                                         "mean")}
        return self._set_arrays(
            {"rects": joined("rects"), "threshold": f32["threshold"],
             "left": shifted("left", node_base), "right": shifted("right", node_base),
             "leaf": shifted("leaf", leaf_base)},
            {"p_head": f32["p_head"], "trace": f32["trace"], "mean": f32["mean"],
             "cov": joined("cov"), "n_samples": joined("n_samples")},
            node_base, (cfg.patch, cfg.patch))

    # --- files ----------------------------------------------------------------------------

    def to_artefact(self, provenance: dict | None = None, metrics: dict | None = None,
                    config: dict | None = None) -> Artefact:
        """The forest as a ``headpose-forest`` artefact (floats as float32)."""
        self._check_fitted()
        arrays = {"nodes/rects": self.rects_, "nodes/threshold": self.threshold_,
                  "nodes/left": self.left_, "nodes/right": self.right_,
                  "nodes/leaf": self.leaf_, "roots": self.roots_,
                  "leaves/p_head": self.p_head_, "leaves/trace": self.trace_,
                  "leaves/mean": self.mean_, "leaves/cov": self.cov_,
                  "leaves/n_samples": self.n_samples_}
        arrays = {k: v.astype(np.float32) if k in _FLOAT32 else v for k, v in arrays.items()}
        units = {"nodes/rects": "px", "nodes/threshold": "um", "leaves/trace": "mm^2",
                 "leaves/mean": "mm, mm, mm, deg, deg, deg",
                 "leaves/cov": "offset mm^2, angle deg^2"}
        attrs = {"patch_width": self.patch_size_[0], "patch_height": self.patch_size_[1],
                 "n_trees": self.n_trees}
        return Artefact(format=FOREST_FORMAT, format_version=FOREST_FORMAT_VERSION,
                        arrays=arrays, units=units, attrs=attrs, config=config or {},
                        provenance=provenance or {}, metrics=metrics or {})

    def save(self, path: Path, force: bool = False, provenance: dict | None = None,
             metrics: dict | None = None, config: dict | None = None) -> None:
        """Write the forest as a ``headpose-forest`` HDF5 artefact (atomic)."""
        write_artefact(Path(path), self.to_artefact(provenance, metrics, config), force)

    @classmethod
    def load(cls, path: Path | str) -> HeadPoseForest:
        """Read a ``headpose-forest`` artefact (``"default"``: the shipped forest).

        Raises
        ------
        ArtefactError
            Missing, foreign or incomplete file, or another format version than
            ``FOREST_FORMAT_VERSION``.
        """
        path = resolve_model_path(path, DEFAULT_FILE, "head-pose forest",
                                  "frog train-headpose --synthetic 3000")
        art = read_artefact(path, FOREST_FORMAT, FOREST_FORMAT_VERSION, hint=_FIX,
                            min_version=FOREST_FORMAT_VERSION)
        arr = art.arrays
        try:
            forest = cls()
            forest._set_arrays(
                {k: arr[f"nodes/{k}"] for k in ("rects", "threshold", "left", "right",
                                                "leaf")},
                {k: arr[f"leaves/{k}"] for k in ("p_head", "trace", "mean", "cov",
                                                 "n_samples")},
                arr["roots"], (art.attrs["patch_width"], art.attrs["patch_height"]))
        except KeyError as exc:
            raise ArtefactError(f"{path} lacks {exc.args[0]}: {_FIX}") from None
        forest.metadata_ = {"config": art.config, "provenance": art.provenance,
                            "metrics": art.metrics, "created": art.created}
        return forest

    @classmethod
    def from_fanelli(cls, folder: Path, n_trees: int | None = None,
                     prefix: str = "new_") -> HeadPoseForest:
        """Read Fanelli's text trees ``PREFIX000.tree`` ... from ``folder``
        (:func:`~frogcli.models.headpose.fanelli.read_fanelli_trees`).

        Raises
        ------
        DataError
            No trees, a malformed tree (the file and line), or trees of different sizes.
        """
        return cls()._set_arrays(*read_fanelli_trees(folder, n_trees, prefix))
