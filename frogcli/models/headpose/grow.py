"""Growing the trees of a head-pose forest (Fanelli et al.'s training).

At each node the best of ``n_tests`` random pairs of pool rectangles × ``n_thresholds``
thresholds is kept by the paper's objective: the classification information gain ``U_C``
(entropy of head / not head) and the regression gain ``U_R`` (log-determinants of the
offset and angle covariances of the head patches), combined by the ``interleaved`` (one of
the two per node, at random), ``linear`` (``U_C + alpha * max(p_head - t_p, 0) * U_R``) or
``exponential`` (``U_C + (1 - exp(-depth / lam)) * U_R``) weighting. All candidate splits of
a node are scored at once: a matrix product of their split masks with 20 label moments.

Trees are independent (tree ``t`` draws from ``(seed, t)``), so they grow in worker
processes when asked (``n_jobs``), with the same result as one after the other.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np

from frogcli.models.headpose.config import ForestConfig
from frogcli.models.headpose.patches import MEAN_SCALE, PatchSet

_REG_EPS = 1.0  # mm² / deg² added to covariances: a side with one patch stays finite
_MASK_BUDGET = 16_000_000  # split-mask elements scored at once (float32: 64 MB)
# the six distinct entries of a symmetric 3x3 matrix: xx, yy, zz, xy, xz, yz
_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _entropy(p: np.ndarray) -> np.ndarray:
    q = 1.0 - p
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -(np.where(p > 0, p * np.log(p), 0.0) + np.where(q > 0, q * np.log(q), 0.0))
    return h


def _logdet3(n: np.ndarray, s: np.ndarray, q: np.ndarray) -> np.ndarray:
    """log|cov| of 3-vectors from their count (K,), sums (K, 3) and sums of products
    (K, 6) in :data:`_PAIRS` order; closed form, far cheaper than LAPACK on tiny matrices."""
    safe = np.maximum(n, 1.0)
    m = s / safe[:, None]
    c = q / safe[:, None] - np.stack([m[:, i] * m[:, j] for i, j in _PAIRS], axis=1)
    c[:, :3] += _REG_EPS
    xx, yy, zz, xy, xz, yz = c.T
    det = xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz)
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
    q_off = np.stack([s2[:, i, j] for i, j in _PAIRS], axis=1)
    q_ang = np.stack([s2[:, 3 + i, 3 + j] for i, j in _PAIRS], axis=1)
    return _logdet3(n, s1[:, :3], q_off) + _logdet3(n, s1[:, 3:], q_ang)


def split_gains(go_right: np.ndarray, is_head: np.ndarray, labels: np.ndarray,
                classification: bool = True, regression: bool = True
                ) -> tuple[np.ndarray, np.ndarray]:
    """Classification and regression information gains of candidate splits.

    Parameters
    ----------
    go_right : (n, K) bool
        For each of ``n`` patches and ``K`` candidate splits, whether the patch goes right.
    is_head : (n,) bool
    labels : (n, 6) float
        Offsets (mm) and angles (deg); only head rows count.
    classification, regression : bool
        Which gains are needed (the other is returned as zeros).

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
    products = [lab[:, i] * lab[:, j] for i, j in _PAIRS]
    products += [lab[:, 3 + i] * lab[:, 3 + j] for i, j in _PAIRS]
    moments = np.column_stack([np.ones(n), head, lab, *products])          # (n, 20)
    # float32 products of centred moments: exact enough, and half the memory and time
    right = (go_right.T.astype(np.float32) @ moments.astype(np.float32)).astype(np.float64)
    total = moments.sum(0)
    left = total[None, :] - right
    k = go_right.shape[1]
    n_all, n_head = total[0], total[1]
    u_c = np.zeros(k)
    if classification:
        weighted = np.zeros(k)
        for side in (left, right):
            size = side[:, 0]
            with np.errstate(divide="ignore", invalid="ignore"):
                weighted += size / n_all * _entropy(np.where(size > 0, side[:, 1] / size, 0.0))
        u_c = _entropy(np.array([n_head / n_all]))[0] - weighted
    u_r = np.zeros(k)
    if regression and n_head >= 2:
        def entropy(cols: np.ndarray) -> np.ndarray:
            return (_logdet3(cols[:, 1], cols[:, 2:5], cols[:, 8:14])
                    + _logdet3(cols[:, 1], cols[:, 5:8], cols[:, 14:20]))

        u_r = entropy(total[None])[0] - sum(side[:, 1] / n_head * entropy(side)
                                            for side in (left, right))
    empty = (left[:, 0] < 1) | (right[:, 0] < 1)
    u_c[empty] = -np.inf
    u_r[empty] = -np.inf
    return u_c, u_r


def objective(u_c: np.ndarray, u_r: np.ndarray, p_head: float, depth: int,
              cfg: ForestConfig, regression_node: bool = False) -> np.ndarray:
    """The split score of a node from its gains, by ``cfg.weighting``.

    ``interleaved`` uses ``u_r`` at nodes drawn as regression nodes (``regression_node``)
    and ``u_c`` elsewhere; ``linear`` and ``exponential`` mix the two (see the module).
    """
    if cfg.weighting == "interleaved":
        return u_r if regression_node else u_c
    with np.errstate(invalid="ignore"):  # -inf (an empty side) times 0
        return u_c + _regression_weight(p_head, depth, cfg) * u_r


def _regression_weight(p_head: float, depth: int, cfg: ForestConfig) -> float:
    if cfg.weighting == "linear":
        return cfg.alpha * max(p_head - cfg.t_p, 0.0)
    return 1.0 - float(np.exp(-depth / cfg.lam))


@dataclass
class Tree:
    """One grown tree, rows in pre-order (children and leaves index within the tree).

    ``rects`` (N, 8) int16 px, ``threshold`` (N,) µm, ``left``/``right``/``leaf`` (N,)
    int32 (-1: none); leaves ``p_head``, ``n_samples`` (L,), ``mean`` (L, 6) offset mm and
    angles deg, ``cov`` (L, 2, 3, 3) offset mm² and angle deg² covariances (NaN without
    head patches), ``trace`` (L,) of the offset covariance (inf without head patches).
    """

    rects: np.ndarray
    threshold: np.ndarray
    left: np.ndarray
    right: np.ndarray
    leaf: np.ndarray
    p_head: np.ndarray
    trace: np.ndarray
    mean: np.ndarray
    cov: np.ndarray
    n_samples: np.ndarray


def _pair_values(means: np.ndarray, idx: np.ndarray, a: np.ndarray, b: np.ndarray
                 ) -> np.ndarray:
    """(n, K) int32 test values of patches ``idx``: pool mean ``a`` minus ``b`` (1/16 mm)."""
    flat = means.reshape(-1)
    base = idx[:, None] * means.shape[1]
    return flat[base + a[None]].astype(np.int32) - flat[base + b[None]]


def _best_split(idx: np.ndarray, patches: PatchSet, labels: np.ndarray, depth: int,
                cfg: ForestConfig, rng: np.random.Generator
                ) -> tuple[np.ndarray, float, np.ndarray] | None:
    """The node's test (rects (8,) px, threshold µm, goes-right mask of ``idx``), or None."""
    pool = patches.rects.shape[0]
    a = rng.integers(0, pool, cfg.n_tests)
    b = (a + rng.integers(1, pool, cfg.n_tests)) % pool           # two different rectangles
    sub = idx if idx.size <= cfg.split_samples else \
        np.sort(rng.choice(idx, cfg.split_samples, replace=False))
    values = _pair_values(patches.means, sub, a, b)                     # (n, K)
    picks = rng.integers(0, sub.size, size=(cfg.n_thresholds, cfg.n_tests))
    thresholds = values[picks, np.arange(cfg.n_tests)[None, :]]          # (T, K)
    regression_node = bool(rng.random() < 0.5)
    head = patches.is_head[sub]
    p_head = float(head.mean())
    if cfg.weighting == "interleaved":
        need_c, need_r = not regression_node, regression_node
    else:   # a pure node has no classification gain; weight 0 needs no regression gain
        need_c = 0.0 < p_head < 1.0
        need_r = _regression_weight(p_head, depth, cfg) > 0
    # thresholds scored together, in chunks that keep the masks under ~64 MB
    per = max(1, min(cfg.n_thresholds, _MASK_BUDGET // (sub.size * cfg.n_tests)))
    score = np.concatenate([
        objective(*split_gains((values[:, None, :] > thresholds[None, t:t + per])
                               .reshape(sub.size, -1), head, labels[sub], need_c, need_r),
                  p_head, depth, cfg, regression_node)
        for t in range(0, cfg.n_thresholds, per)]).reshape(cfg.n_thresholds, -1)
    score[np.isnan(score)] = -np.inf           # an empty side: -inf gains times 0
    t, k = np.unravel_index(int(np.argmax(score)), score.shape)
    if not np.isfinite(score[t, k]):
        return None
    threshold = int(thresholds[t, k])
    full = values[:, k] if sub is idx else _pair_values(patches.means, idx, a[k:k + 1],
                                                        b[k:k + 1])[:, 0]
    right = full > threshold
    if right.all() or not right.any():
        return None
    rects = np.concatenate([patches.rects[a[k]], patches.rects[b[k]]])
    # midway between the integer values of training: at inference the exact means of a
    # patch are within 1/32 mm of the stored ones
    return rects, (threshold + 0.5) * 1000.0 / MEAN_SCALE, right


def grow_tree(t: int, patches: PatchSet, labels: np.ndarray, cfg: ForestConfig,
              tick: Callable[[int], None] | None = None) -> Tree:
    """Grow tree ``t`` depth-first (pre-order rows) on its share of ``patches``.

    Parameters
    ----------
    t : int
        Tree number: its patches and tests come from ``(cfg.seed, t)``.
    labels : (N, 6) float64
        Offsets (mm) and angles (deg) of the patches.
    tick : callable, optional
        ``tick(k)``: ``k`` more patches routed (``per_tree * (max_depth + 1)`` in all).
    """
    rng = np.random.default_rng([cfg.seed, t])
    n = len(patches)
    chosen = np.sort(rng.choice(n, size=max(1, round(cfg.tree_share * n)), replace=False))
    nodes: dict[str, list] = {k: [] for k in ("rects", "threshold", "left", "right", "leaf")}
    leaves: dict[str, list] = {k: [] for k in ("p_head", "trace", "mean", "cov",
                                               "n_samples")}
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
            split = _best_split(idx, patches, labels, depth, cfg, rng)
        if tick is not None:
            tick(int(idx.size) * (1 if split is not None else cfg.max_depth + 1 - depth))
        if split is None:
            nodes["rects"].append(np.zeros(8, np.int64))
            nodes["threshold"].append(0.0)
            nodes["leaf"].append(len(leaves["p_head"]))
            _add_leaf(head, labels[idx], leaves)
            continue
        rects, threshold, right = split
        nodes["rects"].append(rects)
        nodes["threshold"].append(threshold)
        nodes["leaf"].append(-1)
        # pushed right first so the left subtree is grown (and numbered) first
        stack.append((idx[right], depth + 1, row, True))
        stack.append((idx[~right], depth + 1, row, False))
    return Tree(np.array(nodes["rects"], np.int16).reshape(-1, 8),
                np.array(nodes["threshold"], np.float64),
                np.array(nodes["left"], np.int32), np.array(nodes["right"], np.int32),
                np.array(nodes["leaf"], np.int32), np.array(leaves["p_head"], np.float64),
                np.array(leaves["trace"], np.float64),
                np.array(leaves["mean"], np.float64).reshape(-1, 6),
                np.array(leaves["cov"], np.float32).reshape(-1, 2, 3, 3),
                np.array(leaves["n_samples"], np.int32))


def _add_leaf(head: np.ndarray, labels: np.ndarray, leaves: dict[str, list]) -> None:
    lab = labels[head]
    leaves["p_head"].append(float(head.mean()) if head.size else 0.0)
    leaves["n_samples"].append(int(head.size))
    if lab.shape[0] >= 1:
        centred = lab - lab.mean(0)
        cov = centred.T @ centred / lab.shape[0]
        leaves["mean"].append(lab.mean(0))
        leaves["cov"].append(np.stack([cov[:3, :3], cov[3:, 3:]]))
        leaves["trace"].append(float(np.trace(cov[:3, :3])))
    else:
        leaves["mean"].append(np.zeros(6))
        leaves["cov"].append(np.full((2, 3, 3), np.nan))
        leaves["trace"].append(float("inf"))


# --- several trees, in worker processes -----------------------------------------------

_JOB: dict = {}     # what forked workers inherit: the patches, labels, config and counter


def _one_blas_thread():
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:         # scikit-learn brings it; without it BLAS runs as it is
        return nullcontext()
    return threadpool_limits(1, user_api="blas")


def _worker_start() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the parent's to handle


def _grow_in_worker(t: int) -> Tree:
    patches, labels, cfg, counter = _JOB["args"]

    def tick(k: int) -> None:
        with counter.get_lock():
            counter.value += k

    with _one_blas_thread():
        return grow_tree(t, patches, labels, cfg, tick)


def grow_forest(patches: PatchSet, cfg: ForestConfig, n_jobs: int = 1,
                progress: Callable[[int, int], None] | None = None) -> list[Tree]:
    """Grow ``cfg.n_trees`` trees, in ``n_jobs`` processes (forked, sharing the patches).

    The same trees whatever ``n_jobs`` (each from its own seed, BLAS on one thread).

    Parameters
    ----------
    progress : callable, optional
        ``progress(done, total)`` in patches routed, summed over trees.
    """
    labels = np.concatenate([patches.offsets, patches.angles], axis=1).astype(np.float64)
    per_tree = max(1, round(cfg.tree_share * len(patches)))
    total = cfg.n_trees * per_tree * (cfg.max_depth + 1)
    jobs = min(n_jobs, cfg.n_trees)
    if jobs <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        done = [0]

        def tick(k: int) -> None:
            done[0] += k
            if progress is not None:
                progress(min(done[0], total), total)

        with _one_blas_thread():
            return [grow_tree(t, patches, labels, cfg, tick) for t in range(cfg.n_trees)]
    ctx = multiprocessing.get_context("fork")
    counter = ctx.Value("q", 0)
    _JOB["args"] = (patches, labels, cfg, counter)
    try:
        with ctx.Pool(jobs, initializer=_worker_start) as pool:
            result = pool.map_async(_grow_in_worker, range(cfg.n_trees), chunksize=1)
            while not result.ready():
                result.wait(0.5)
                if progress is not None:
                    progress(min(counter.value, total), total)
            return result.get()
    finally:
        _JOB.clear()
