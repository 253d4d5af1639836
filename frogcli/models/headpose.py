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
``cov`` (L, 6, 6) (NaN when unknown, e.g. in Fanelli's files), ``n_samples`` (L,).

Training (:meth:`HeadPoseForest.fit`) picks at each node the best of ``n_tests`` random
rectangle pairs × ``n_thresholds`` thresholds by the paper's objective: the classification
information gain ``U_C`` (entropy of head / not head) and the regression gain ``U_R``
(log-determinants of the offset and angle covariances of the head patches), combined by the
``interleaved`` (one of the two per node, at random), ``linear``
(``U_C + alpha * max(p_head - t_p, 0) * U_R``) or ``exponential``
(``U_C + (1 - exp(-depth / lam)) * U_R``) weighting. All patches at a node and all candidate
splits are evaluated at once (a matrix product of split masks with label moments).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from frogcli.errors import ArtefactError, ConfigError, DataError, NotFittedError
from frogcli.features.depth import (
    DEPTH_SCALE,
    Integrals,
    corner_offsets,
    integral_images,
    pair_test_matrix,
)
from frogcli.io.artefacts import Artefact, read_artefact, resolve_model_path, write_artefact

FOREST_FORMAT = "headpose-forest"
FOREST_FORMAT_VERSION = 1
DEFAULT_FILE = "headpose-default.h5"
_FIX = "retrain with frog train-headpose"
WEIGHTINGS = ("interleaved", "linear", "exponential")
_REG_EPS = 1.0  # mm² / deg² added to covariances: a side with one patch stays finite
_MASK_BUDGET = 16_000_000  # split-mask elements evaluated at once (float32: 64 MB)


@dataclass(frozen=True)
class ForestConfig:
    """How a forest is trained.

    Attributes
    ----------
    n_trees, max_depth, min_samples : int
        Trees; a node becomes a leaf at ``max_depth`` or below ``min_samples`` patches.
    patch : int
        Patch side (px).
    max_rect : int
        Largest rectangle side in a test (px).
    n_tests, n_thresholds : int
        Random rectangle pairs per node and thresholds per pair.
    weighting : str
        ``interleaved``, ``linear`` or ``exponential``.
    alpha, t_p : float
        Linear weighting: ``U_C + alpha * max(p_head - t_p, 0) * U_R``.
    lam : float
        Exponential weighting: ``U_C + (1 - exp(-depth / lam)) * U_R``.
    tree_share : float
        Share of the patches each tree is trained on (drawn without replacement).
    seed : int
        Every random choice; the same seed and patches, the same forest.
    """

    n_trees: int = 10
    max_depth: int = 15
    min_samples: int = 20
    patch: int = 80
    max_rect: int = 40
    n_tests: int = 200
    n_thresholds: int = 8
    weighting: str = "linear"
    alpha: float = 1.0
    t_p: float = 0.8
    lam: float = 5.0
    tree_share: float = 0.8
    seed: int = 0

    def check(self) -> None:
        """Raise :class:`ConfigError` on values that cannot train."""
        if self.weighting not in WEIGHTINGS:
            raise ConfigError(f"forest.weighting {self.weighting!r} is not one of "
                              f"{', '.join(WEIGHTINGS)}")
        if self.max_rect < 1 or self.max_rect > self.patch:
            raise ConfigError(f"forest.max_rect {self.max_rect} must be in 1..patch "
                              f"({self.patch})")
        if min(self.n_trees, self.n_tests, self.n_thresholds, self.min_samples) < 1:
            raise ConfigError("forest.n_trees, n_tests, n_thresholds and min_samples must "
                              "be at least 1")
        if not 0 < self.tree_share <= 1:
            raise ConfigError(f"forest.tree_share {self.tree_share} must be in (0, 1]")


@dataclass(frozen=True)
class PatchSet:
    """Training patches, each with its own integral images.

    Attributes
    ----------
    integrals : Integrals
        Stack (N, patch+1, patch+1) of depth (mm) and valid-mask sums.
    is_head : (N,) bool
        The patch centre is on the head.
    offsets : (N, 3) float64
        Head centre minus the patch centre's 3-D point (mm); meaningful for head patches.
    angles : (N, 3) float64
        Head pitch, yaw, roll (degrees).
    """

    integrals: Integrals
    is_head: np.ndarray
    offsets: np.ndarray
    angles: np.ndarray

    def __len__(self) -> int:
        return int(self.is_head.shape[0])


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
        self.cov_ = np.asarray(leaves["cov"], np.float32).reshape(-1, 6, 6)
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

    def fit(self, patches: PatchSet,
            progress: Callable[[int, int], None] | None = None) -> HeadPoseForest:
        """Grow ``n_trees`` trees on ``patches``.

        Parameters
        ----------
        patches : PatchSet
        progress : callable, optional
            ``progress(done, total)`` in patches routed, summed over trees.

        Raises
        ------
        DataError
            No head patch, or patches of another size than ``config.patch``.
        """
        cfg = self.config
        cfg.check()
        n = len(patches)
        side = patches.integrals.shape
        if side != (cfg.patch, cfg.patch):
            raise DataError(f"training patches are {side[1]}x{side[0]} px, the config says "
                            f"{cfg.patch}x{cfg.patch}")
        if n == 0 or not patches.is_head.any():
            raise DataError(f"{n} training patches with no head patch: nothing to learn")
        labels = np.concatenate([patches.offsets, patches.angles], axis=1).astype(np.float64)
        nodes: dict[str, list] = {k: [] for k in ("rects", "threshold", "left", "right",
                                                  "leaf")}
        leaves: dict[str, list] = {k: [] for k in ("p_head", "trace", "mean", "cov",
                                                   "n_samples")}
        roots = []
        per_tree = max(1, round(cfg.tree_share * n))
        total = cfg.n_trees * per_tree * (cfg.max_depth + 1)
        done = [0]
        start = time.perf_counter()
        for t in range(cfg.n_trees):
            rng = np.random.default_rng([cfg.seed, t])
            chosen = np.sort(rng.choice(n, size=per_tree, replace=False))
            roots.append(len(nodes["left"]))
            _grow(chosen, patches, labels, cfg, rng, nodes, leaves, done, total, progress)
        self.train_seconds_ = time.perf_counter() - start
        self.n_train_patches_ = n
        return self._set_arrays(
            {"rects": np.array(nodes["rects"], np.int16).reshape(-1, 8),
             "threshold": np.array(nodes["threshold"]), "left": np.array(nodes["left"]),
             "right": np.array(nodes["right"]), "leaf": np.array(nodes["leaf"])},
            {"p_head": np.array(leaves["p_head"]), "trace": np.array(leaves["trace"]),
             "mean": np.array(leaves["mean"]).reshape(-1, 6),
             "cov": np.array(leaves["cov"]).reshape(-1, 6, 6),
             "n_samples": np.array(leaves["n_samples"])},
            np.array(roots), (cfg.patch, cfg.patch))

    # --- files ----------------------------------------------------------------------------

    def to_artefact(self, provenance: dict | None = None, metrics: dict | None = None,
                    config: dict | None = None) -> Artefact:
        """The forest as a ``headpose-forest`` artefact."""
        self._check_fitted()
        arrays = {"nodes/rects": self.rects_, "nodes/threshold": self.threshold_,
                  "nodes/left": self.left_, "nodes/right": self.right_,
                  "nodes/leaf": self.leaf_, "roots": self.roots_,
                  "leaves/p_head": self.p_head_, "leaves/trace": self.trace_,
                  "leaves/mean": self.mean_, "leaves/cov": self.cov_,
                  "leaves/n_samples": self.n_samples_}
        units = {"nodes/rects": "px", "nodes/threshold": "um", "leaves/trace": "mm^2",
                 "leaves/mean": "mm, mm, mm, deg, deg, deg",
                 "leaves/cov": "mm^2 / mm deg / deg^2"}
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
        """Read Fanelli's text trees ``PREFIX000.tree`` ... from ``folder``.

        Parameters
        ----------
        folder : Path
            Holds the trees (and ``config.txt``, whose ``#Trees_no`` is used when
            ``n_trees`` is not given).

        Raises
        ------
        DataError
            No trees, a malformed tree (the file and line), or trees of different sizes.
        """
        folder = Path(folder)
        if n_trees is None:
            n_trees = _fanelli_tree_count(folder, prefix)
        nodes: dict[str, list] = {k: [] for k in ("rects", "threshold", "left", "right",
                                                  "leaf")}
        leaves: dict[str, list] = {k: [] for k in ("p_head", "trace", "mean", "n_samples")}
        roots = []
        size = None
        for t in range(n_trees):
            path = folder / f"{prefix}{t:03d}.tree"
            tree_size = _read_fanelli_tree(path, nodes, leaves, roots)
            if size is not None and tree_size != size:
                raise DataError(f"{path}: patch {tree_size} differs from the first tree's "
                                f"{size}")
            size = tree_size
        n_leaves = len(leaves["p_head"])
        return cls()._set_arrays(
            {k: np.array(v) for k, v in nodes.items()},
            {"p_head": np.array(leaves["p_head"]), "trace": np.array(leaves["trace"]),
             "mean": np.array(leaves["mean"]), "n_samples": np.zeros(n_leaves, np.int32),
             "cov": np.full((n_leaves, 6, 6), np.nan, np.float32)},
            np.array(roots), size)


# --- Fanelli's text trees ---------------------------------------------------------------

def _fanelli_tree_count(folder: Path, prefix: str) -> int:
    cfg = folder / "config.txt"
    if cfg.is_file():
        lines = [line.strip() for line in cfg.read_text().splitlines()]
        for i, line in enumerate(lines[:-1]):
            if line.lower().startswith("#trees_no"):
                try:
                    return int(lines[i + 1])
                except ValueError:
                    break
    count = len(list(folder.glob(f"{prefix}*.tree")))
    if count == 0:
        raise DataError(f"{folder} holds no {prefix}NNN.tree files: pass the folder of "
                        "Fanelli's trees")
    return count


def _read_fanelli_tree(path: Path, nodes: dict[str, list], leaves: dict[str, list],
                       roots: list[int]) -> tuple[int, int]:
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise DataError(f"cannot read tree {path}: {exc.strerror}") from None
    try:
        width, height = (int(v) for v in lines[0].split()[:2])
    except (IndexError, ValueError):
        raise DataError(f"{path}:1: expected 'patch_width patch_height'") from None
    base = len(nodes["left"])
    roots.append(base)
    stack: list[int] = []   # split nodes waiting for their right child
    pending_left: list[bool] = []
    for number, line in enumerate(lines[1:], start=2):
        tokens = line.split()
        if not tokens:
            continue
        index = len(nodes["left"])
        try:
            is_split, is_leaf = int(tokens[1]), int(tokens[2])
            if is_split:
                th = float(tokens[3])
                channel = int(tokens[4])
                rect = [int(v) for v in tokens[5:13]]
                if channel != 0 or len(rect) != 8:
                    raise ValueError
            elif is_leaf:
                values = [float(v) for v in tokens[3:11]]
                if len(values) != 8:
                    raise ValueError
            else:
                raise ValueError
        except (IndexError, ValueError):
            raise DataError(f"{path}:{number}: not a split 'depth 1 0 th 0 x1 y1 w1 h1 x2 y2 "
                            "w2 h2' nor a leaf 'depth 0 1 p trace m0..m5'") from None
        if stack:
            parent = stack[-1]
            if pending_left[-1]:
                nodes["left"][parent] = index
                pending_left[-1] = False
            else:
                nodes["right"][parent] = index
                stack.pop()
                pending_left.pop()
        elif index != base:
            raise DataError(f"{path}:{number}: a node after the tree is complete")
        nodes["left"].append(-1)
        nodes["right"].append(-1)
        if is_split:
            nodes["rects"].append(rect)
            nodes["threshold"].append(th)
            nodes["leaf"].append(-1)
            stack.append(index)
            pending_left.append(True)
        else:
            nodes["rects"].append([0] * 8)
            nodes["threshold"].append(0.0)
            nodes["leaf"].append(len(leaves["p_head"]))
            leaves["p_head"].append(values[0])
            leaves["trace"].append(values[1])
            leaves["mean"].append(values[2:8])
    if stack or len(nodes["left"]) == base:
        raise DataError(f"{path}: the tree ends before all its nodes are read (truncated)")
    return width, height


# --- growing ----------------------------------------------------------------------------

def _entropy(p: np.ndarray) -> np.ndarray:
    q = 1.0 - p
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -(np.where(p > 0, p * np.log(p), 0.0) + np.where(q > 0, q * np.log(q), 0.0))
    return h


def _logdet3(n: np.ndarray, s1: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """log|cov| of 3-vectors from their count (K,), sums (K, 3) and outer sums (K, 3, 3)."""
    safe = np.maximum(n, 1.0)[:, None, None]
    mean = s1[:, :, None] / safe
    c = s2 / safe - mean @ mean.transpose(0, 2, 1) + _REG_EPS * np.eye(3)
    # closed-form 3x3 determinant: far cheaper than LAPACK on many tiny matrices
    det = (c[:, 0, 0] * (c[:, 1, 1] * c[:, 2, 2] - c[:, 1, 2] * c[:, 2, 1])
           - c[:, 0, 1] * (c[:, 1, 0] * c[:, 2, 2] - c[:, 1, 2] * c[:, 2, 0])
           + c[:, 0, 2] * (c[:, 1, 0] * c[:, 2, 1] - c[:, 1, 1] * c[:, 2, 0]))
    return np.log(np.maximum(det, _REG_EPS ** 3))


def regression_entropy(n: np.ndarray, s1: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """Differential-entropy term of the head patches: log|Σ_offset| + log|Σ_angles|.

    Parameters
    ----------
    n : (K,) float
        Head patches.
    s1 : (K, 6) float
        Sums of the labels (offset mm, angles deg).
    s2 : (K, 6, 6) float
        Sums of the labels' outer products.
    """
    return (_logdet3(n, s1[:, :3], s2[:, :3, :3]) + _logdet3(n, s1[:, 3:], s2[:, 3:, 3:]))


def split_gains(go_right: np.ndarray, is_head: np.ndarray, labels: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Classification and regression information gains of candidate splits.

    Parameters
    ----------
    go_right : (n, K) bool
        For each of ``n`` patches and ``K`` candidate splits, whether the patch goes right.
    is_head : (n,) bool
    labels : (n, 6) float
        Offsets (mm) and angles (deg); only head rows count.

    Returns
    -------
    u_c, u_r : (K,) float
        ``H(P) - sum_i |P_i|/|P| H(P_i)`` over head / not head, and
        ``E(P^h) - sum_i |P_i^h|/|P^h| E(P_i^h)`` with ``E = log|Σ_offset| + log|Σ_angles|``
        over the head patches (0 when the node has fewer than 2 head patches). A split with
        an empty side has gain ``-inf``.
    """
    n = go_right.shape[0]
    head = is_head.astype(np.float64)
    lab = labels * head[:, None]
    lab = lab - (lab.sum(0) / max(head.sum(), 1.0)) * head[:, None]  # centred: stabler
    outer = (lab[:, :, None] * lab[:, None, :]).reshape(n, 36)
    moments = np.concatenate([np.ones((n, 1)), head[:, None], lab, outer], axis=1)
    # float32 products of centred moments: exact enough, and half the memory and time
    right = (moments.astype(np.float32).T @ go_right.astype(np.float32)).astype(np.float64)
    total = moments.sum(0)[:, None]
    left = total - right
    k = go_right.shape[1]
    gains_c = np.empty(k)
    n_all = total[0, 0]
    h_parent = _entropy(np.array([total[1, 0] / n_all]))[0]
    weighted = np.zeros(k)
    for side in (left, right):
        size = side[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            weighted += size / n_all * _entropy(np.where(size > 0, side[1] / size, 0.0))
    gains_c[:] = h_parent - weighted
    n_head = total[1, 0]
    if n_head >= 2:
        parent = regression_entropy(total[1], total[2:8].T, total[8:].T.reshape(1, 6, 6))[0]
        gains_r = parent.copy() * np.ones(k)
        for side in (left, right):
            gains_r -= side[1] / n_head * regression_entropy(
                side[1], side[2:8].T, side[8:].T.reshape(k, 6, 6))
    else:
        gains_r = np.zeros(k)
    empty = (left[0] < 1) | (right[0] < 1)
    gains_c[empty] = -np.inf
    gains_r[empty] = -np.inf
    return gains_c, gains_r


def objective(u_c: np.ndarray, u_r: np.ndarray, p_head: float, depth: int,
              cfg: ForestConfig, regression_node: bool = False) -> np.ndarray:
    """The split score of a node from its gains, by ``cfg.weighting``.

    ``interleaved`` uses ``u_r`` at nodes drawn as regression nodes (``regression_node``)
    and ``u_c`` elsewhere; ``linear`` and ``exponential`` mix the two (see the module).
    """
    if cfg.weighting == "interleaved":
        return u_r if regression_node else u_c
    weight = (cfg.alpha * max(p_head - cfg.t_p, 0.0) if cfg.weighting == "linear"
              else 1.0 - np.exp(-depth / cfg.lam))
    with np.errstate(invalid="ignore"):  # -inf (an empty side) times 0
        return u_c + weight * u_r


def _random_rects(rng: np.random.Generator, count: int, cfg: ForestConfig) -> np.ndarray:
    size = rng.integers(1, cfg.max_rect + 1, size=(count, 2, 2))          # (w, h) per rect
    pos = (rng.random((count, 2, 2)) * (cfg.patch - size + 1)).astype(np.int64)
    rects = np.concatenate([pos, size], axis=2)                             # x, y, w, h
    return rects.reshape(count, 8)


def _make_leaf(idx: np.ndarray, patches: PatchSet, labels: np.ndarray,
               leaves: dict[str, list]) -> None:
    head = patches.is_head[idx]
    lab = labels[idx][head]
    leaves["p_head"].append(float(head.mean()) if idx.size else 0.0)
    leaves["n_samples"].append(int(idx.size))
    if lab.shape[0] >= 1:
        mean = lab.mean(0)
        cov = np.cov(lab.T, bias=True) if lab.shape[0] > 1 else np.zeros((6, 6))
        leaves["mean"].append(mean)
        leaves["cov"].append(cov.astype(np.float32))
        leaves["trace"].append(float(np.trace(cov[:3, :3])))
    else:
        leaves["mean"].append(np.zeros(6))
        leaves["cov"].append(np.full((6, 6), np.nan, np.float32))
        leaves["trace"].append(float("inf"))


def _grow(chosen: np.ndarray, patches: PatchSet, labels: np.ndarray, cfg: ForestConfig,
          rng: np.random.Generator, nodes: dict[str, list], leaves: dict[str, list],
          done: list[int], total: int, progress: Callable[[int, int], None] | None) -> None:
    """Grow one tree depth-first (pre-order rows) from the patches ``chosen``."""
    stack: list[tuple[np.ndarray, int, int, bool]] = [(chosen, 0, -1, False)]
    while stack:
        idx, depth, parent, is_right = stack.pop()
        row = len(nodes["left"])
        if parent >= 0:
            nodes["right" if is_right else "left"][parent] = row
        nodes["left"].append(-1)
        nodes["right"].append(-1)
        head = patches.is_head[idx]
        split = None
        if depth < cfg.max_depth and idx.size >= cfg.min_samples and head.any():
            rects = _random_rects(rng, cfg.n_tests, cfg)
            values = pair_test_matrix(patches.integrals, idx, rects)       # (n, K)
            picks = rng.integers(0, idx.size, size=(cfg.n_thresholds, cfg.n_tests))
            thresholds = values[picks, np.arange(cfg.n_tests)[None, :]]       # (T, K)
            p_head = float(head.mean())
            regression_node = bool(rng.random() < 0.5)
            # thresholds evaluated together, in chunks that keep the masks under ~64 MB
            per = max(1, min(cfg.n_thresholds, _MASK_BUDGET // (idx.size * cfg.n_tests)))
            score = np.concatenate([
                objective(*split_gains((values[:, None, :] > thresholds[None, t:t + per])
                                       .reshape(idx.size, -1), head, labels[idx]),
                          p_head, depth, cfg, regression_node)
                for t in range(0, cfg.n_thresholds, per)]).reshape(cfg.n_thresholds, -1)
            score[np.isnan(score)] = -np.inf       # an empty side: -inf gains times 0
            t, k = np.unravel_index(int(np.argmax(score)), score.shape)
            if np.isfinite(score[t, k]):
                split = (rects[k], float(thresholds[t, k]), values[:, k] > thresholds[t, k])
        done[0] += idx.size
        if progress is not None:
            progress(min(done[0], total), total)
        if split is None:
            nodes["rects"].append([0] * 8)
            nodes["threshold"].append(0.0)
            nodes["leaf"].append(len(leaves["p_head"]))
            _make_leaf(idx, patches, labels, leaves)
            done[0] += idx.size * (cfg.max_depth - depth)
            continue
        rect, threshold, right = split
        nodes["rects"].append([int(v) for v in rect])
        nodes["threshold"].append(threshold)
        nodes["leaf"].append(-1)
        # Pushed right first so the left subtree is grown (and numbered) first.
        stack.append((idx[right], depth + 1, row, True))
        stack.append((idx[~right], depth + 1, row, False))


# --- training patches -------------------------------------------------------------------

def sample_patches(depth: np.ndarray, fx: float, fy: float, cx: float, cy: float,
                   center_mm: np.ndarray, angles_deg: np.ndarray,
                   head_mask: np.ndarray | None, rng: np.random.Generator, n_head: int,
                   n_other: int, patch: int = 80, max_depth_mm: float = 2000.0,
                   head_radius_mm: float = 100.0) -> PatchSet:
    """Random training patches of one frame, preprocessed as at inference.

    Depth at or beyond ``max_depth_mm`` is dropped; a patch lies inside the image, its
    centre pixel has depth and more than a tenth of its pixels do (the inference rule).

    Parameters
    ----------
    depth : (H, W) uint16
        Depth (mm).
    fx, fy, cx, cy : float
        Intrinsics (px).
    center_mm, angles_deg : (3,) float
        Head centre (mm) and pitch, yaw, roll (deg).
    head_mask : (H, W) bool or None
        Head pixels; None: a pixel is head when its 3-D point is within ``head_radius_mm``
        of the head centre (real frames have no mask).
    n_head, n_other : int
        Patches wanted with the centre on the head and elsewhere (fewer when the frame has
        fewer candidates).

    Returns
    -------
    PatchSet of ``<= n_head + n_other`` patches.
    """
    z = depth.astype(np.float64)
    z[(z <= 0) | (z >= max_depth_mm)] = 0
    h, w = z.shape
    half = patch // 2
    v, u = np.mgrid[0:h, 0:w]
    inside = (v >= half) & (v < h - (patch - half)) & (u >= half) & (u < w - (patch - half))
    valid = inside & (z > 0)
    pts = np.stack([z * (u - cx) / fx, z * (v - cy) / fy, z], axis=-1)
    if head_mask is None:
        head_mask = np.linalg.norm(pts - center_mm, axis=-1) < head_radius_mm
    picks = []
    for want, mask in ((n_head, valid & head_mask), (n_other, valid & ~head_mask)):
        cand = np.flatnonzero(mask)
        if cand.size and want > 0:
            picks.append(rng.choice(cand, size=min(want, cand.size), replace=False))
    flat = np.concatenate(picks) if picks else np.zeros(0, np.int64)
    pv, pu = np.divmod(flat, w)
    crops = np.stack([z[a - half:a - half + patch, b - half:b - half + patch]
                      for a, b in zip(pv, pu, strict=True)]) if flat.size else \
        np.zeros((0, patch, patch))
    enough = (crops > 0).sum(axis=(1, 2)) > (patch * patch) // 10
    crops, pv, pu = crops[enough], pv[enough], pu[enough]
    is_head = head_mask[pv, pu]
    offsets = np.asarray(center_mm, np.float64) - pts[pv, pu]
    angles = np.broadcast_to(np.asarray(angles_deg, np.float64), offsets.shape).copy()
    return PatchSet(integral_images(crops.astype(np.float32), dtype=np.float32), is_head,
                    offsets, angles)


def concat_patches(sets: list[PatchSet]) -> PatchSet:
    """One PatchSet of several (same patch size)."""
    return PatchSet(Integrals(np.concatenate([s.integrals.depth for s in sets]),
                              np.concatenate([s.integrals.count for s in sets])),
                    np.concatenate([s.is_head for s in sets]),
                    np.concatenate([s.offsets for s in sets]),
                    np.concatenate([s.angles for s in sets]))
