"""Head pose from one depth frame: patches at a stride -> forest -> votes -> clusters ->
mean shift -> heads.

The stages follow Fanelli's ``CRForestEstimator`` (the one shipped with the DAGM 2011
trees), so that his forest run here gives his numbers:

1. depth (mm) beyond ``max_depth_mm`` is dropped; each pixel's 3-D point is
   ``z (u - cx) / fx, z (v - cy) / fy, z`` (mm);
2. patches of the forest's size start at every ``stride`` px inside the bounding box of the
   valid pixels (grown by half a patch), and are kept when their centre pixel has depth and
   more than a tenth of their pixels do;
3. all patches go through the trees together (:meth:`HeadPoseForest.apply`), a group of
   trees at a time, dropping the patches whose mean ``p(head)`` can no longer reach the
   voting threshold (exact: the votes are those of every tree on every patch);
4. a patch votes when the mean ``p(head)`` of its leaves is at least
   ``mean_prob_threshold``; each of its leaves with ``p(head) >= prob_threshold`` and
   offset-covariance trace below ``max_variance`` (mm²) casts one vote: the patch centre's
   point plus the leaf's mean offset, with the leaf's angles;
5. votes join the first cluster whose centre is nearer than ``236.4 / cluster_ratio`` mm
   (centres are re-computed every 10 votes; at most ``max_clusters``);
6. in each cluster, mean shift (``ms_iterations``, radius ``236.4 / ms_ratio`` mm) from the
   cluster mean and from ``ms_seeds - 1`` random votes (OpenCV's RNG seeded with 100, as
   the original); the seed that gathers most votes wins;
7. clusters are taken from the largest; one with fewer than
   ``round(head_threshold * trees / stride²)`` votes ends the list. A head is the mean of
   its cluster's votes, or of the ``keep_share`` of them with the smallest leaf trace; its
   angles, with ``angle_floor_deg2 > 0`` and leaves that know their angle variances (ours,
   not Fanelli's), are the precision-weighted mean of the votes' angles (each leaf a
   Gaussian: weight ``1 / (variance + floor)`` per angle), which keeps the leaves that saw
   a narrow range of poses from being outvoted by the vague ones (held-out renders, 3000-
   render forest: yaw / roll MAE 19.9 / 13.3 -> 15.2 / 11.0 deg).

This module is the estimator of one frame; running it over folders of frames is
:mod:`.frames`, training a forest :mod:`.train`.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from frogcli.errors import ConfigError
from frogcli.features.depth import Integrals
from frogcli.io.biwi import DepthIntrinsics, check_depth_image
from frogcli.models.headpose import HeadPoseForest

#: Fanelli's average face diameter (mm): the clustering and mean-shift radii are fractions.
AVG_FACE_DIAMETER = 236.4
_CV_RNG_MULTIPLIER = 4164903690


@dataclass(frozen=True)
class HeadPoseConfig:
    """Inference settings (defaults: Fanelli's ``config.txt`` and code, except
    ``max_depth_mm``: his 1300 mm suits people at about 1 m, the renders reach 1.6 m; and
    ``head_threshold``: his 400 misses most heads with our forests, whose leaves are
    less often pure, so fewer patches vote; 100 keeps 97 % of held-out renders).

    Attributes
    ----------
    stride : int
        Patch spacing (px).
    max_depth_mm : float
        Depth beyond this is background.
    max_variance : float
        Largest leaf offset-covariance trace that votes (mm²).
    prob_threshold, mean_prob_threshold : float
        ``p(head)`` a leaf needs to vote, and the mean over a patch's leaves it needs.
    cluster_ratio, ms_ratio : float
        Clustering radius ``236.4 / cluster_ratio`` mm, mean-shift radius ``236.4 / ms_ratio``.
    head_threshold : float
        Votes a head needs at stride 1 per tree (scaled by trees / stride²).
    ms_iterations, ms_seeds, max_clusters, max_heads : int
    keep_share : float
        Share of a cluster's votes (smallest trace first) averaged into the head.
    angle_floor_deg2 : float
        Added to each leaf's angle variances (deg²) in the precision-weighted angle mean;
        0 gives the plain mean (Fanelli's). Leaves without variances (Fanelli's files)
        always give the plain mean.
    """

    stride: int = 8
    max_depth_mm: float = 2000.0
    max_variance: float = 500.0
    prob_threshold: float = 1.0
    mean_prob_threshold: float = 0.9
    cluster_ratio: float = 1.4
    ms_ratio: float = 5.0
    head_threshold: float = 100.0
    ms_iterations: int = 10
    ms_seeds: int = 8
    max_clusters: int = 20
    max_heads: int = 1
    keep_share: float = 1.0
    angle_floor_deg2: float = 16.0

    def check(self) -> None:
        """Raise :class:`ConfigError` on values that cannot run."""
        if self.stride < 1:
            raise ConfigError(f"stride {self.stride} must be at least 1 px")
        if not 0 < self.keep_share <= 1:
            raise ConfigError(f"keep_share {self.keep_share} must be in (0, 1]")
        if self.angle_floor_deg2 < 0:
            raise ConfigError(f"angle_floor_deg2 {self.angle_floor_deg2} must be >= 0")
        if min(self.ms_seeds, self.max_clusters, self.max_heads, self.ms_iterations) < 1:
            raise ConfigError("ms_seeds, max_clusters, max_heads and ms_iterations must be "
                              "at least 1")


@dataclass(frozen=True)
class HeadEstimate:
    """One detected head.

    Attributes
    ----------
    center_mm : (3,) float
        Head centre in the camera frame (mm).
    angles_deg : (3,) float
        Pitch, yaw, roll (degrees; see :mod:`frogcli.io.biwi`).
    n_votes : int
        Votes of its cluster after mean shift.
    """

    center_mm: np.ndarray
    angles_deg: np.ndarray
    n_votes: int


@dataclass(frozen=True)
class FrameEstimate:
    """What one frame gave.

    Attributes
    ----------
    heads : list of HeadEstimate
        Largest cluster first.
    n_patches, n_votes : int
        Patches sent down the forest and votes cast.
    timings_ms : dict
        ``prepare``, ``forest``, ``votes``, ``cluster``, ``total``.
    """

    heads: list[HeadEstimate]
    n_patches: int
    n_votes: int
    timings_ms: dict[str, float] = field(default_factory=dict)


def patch_grid(z: np.ndarray, width: int, height: int, stride: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """Top-left corners ``(y0, x0)`` of the candidate patches (Fanelli's bounding box)."""
    rows = np.flatnonzero(z.any(axis=1))
    cols = np.flatnonzero(z.any(axis=0))
    if rows.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    h, w = z.shape
    bx = min(w - 1, max(0, int(cols[0]) - width // 2))
    by = min(h - 1, max(0, int(rows[0]) - height // 2))
    bw = max(0, min(int(cols[-1]) - int(cols[0]) + width, w - bx))
    bh = max(0, min(int(rows[-1]) - int(rows[0]) + height, h - by))
    ys = np.arange(by, by + bh - height, stride)
    xs = np.arange(bx, bx + bw - width, stride)
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    return yy.reshape(-1).astype(np.int64), xx.reshape(-1).astype(np.int64)


def estimate_head_pose(depth: np.ndarray, intr: DepthIntrinsics, forest: HeadPoseForest,
                       config: HeadPoseConfig | None = None) -> FrameEstimate:
    """Heads in one depth frame.

    Parameters
    ----------
    depth : (H, W) uint16
        Depth (mm), 0 = none.
    intr : DepthIntrinsics
    forest : HeadPoseForest
    config : HeadPoseConfig

    Returns
    -------
    FrameEstimate

    Raises
    ------
    DataError
        ``depth`` is not a one-channel integer image.
    """
    cfg = config or HeadPoseConfig()
    cfg.check()
    t0 = time.perf_counter()
    depth = check_depth_image(depth, "depth frame")
    pw, ph = forest.patch_size
    z = np.where(depth < cfg.max_depth_mm, depth, 0).astype(np.uint16)
    # one two-channel integral (depth, valid) is the forest's complex look-up table as it
    # is: real = depth sums, imaginary = valid counts, no copy
    both = cv2.integral(np.dstack([z, (z > 0).astype(np.uint16)]), sdepth=cv2.CV_64F)
    table = both.reshape(-1).view(np.complex128)
    integrals = Integrals(both[None, :, :, 0], both[None, :, :, 1])
    y0, x0 = patch_grid(z, pw, ph, cfg.stride)
    keep = z[y0 + ph // 2, x0 + pw // 2] > 0
    y0, x0 = y0[keep], x0[keep]
    count = both[:, :, 1]
    filled = (count[y0 + ph, x0 + pw] - count[y0, x0 + pw] - count[y0 + ph, x0]
              + count[y0, x0])
    keep = filled > (pw * ph) // 10
    y0, x0 = y0[keep], x0[keep]
    t1 = time.perf_counter()
    patch, leaves = _cascade(forest, integrals, y0, x0, cfg.mean_prob_threshold, table)
    t2 = time.perf_counter()
    cv, cu = y0[patch] + ph // 2, x0[patch] + pw // 2
    zc = z[cv, cu].astype(np.float64)
    centres = np.stack([zc * (cu - intr.cx) / intr.fx, zc * (cv - intr.cy) / intr.fy, zc], 1)
    votes, traces, angle_var = cast_votes(leaves, forest, centres.astype(np.float32), cfg,
                                          angle_variances=True)
    t3 = time.perf_counter()
    heads = find_heads(votes, traces, forest.n_trees, cfg, angle_var)
    t4 = time.perf_counter()
    ms = {"prepare": t1 - t0, "forest": t2 - t1, "votes": t3 - t2, "cluster": t4 - t3,
          "total": t4 - t0}
    return FrameEstimate(heads, int(y0.size), int(votes.shape[0]),
                         {k: 1000.0 * v for k, v in ms.items()})


def _cascade(forest: HeadPoseForest, integrals: Integrals, y0: np.ndarray, x0: np.ndarray,
             mean_prob: float, table: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """Leaves of the patches that can still vote, trees group by group.

    A patch votes only when its leaves' mean ``p(head)`` over the T trees reaches
    ``mean_prob``; after k trees with sum S it can reach at most ``(S + T - k) / T``, so it
    is dropped as soon as that is below (it cannot vote): the votes are exactly those of
    running every tree on every patch, for a fraction of the work (most patches are not on
    a head).

    Parameters
    ----------
    table : ndarray, optional
        :meth:`HeadPoseForest.lookup_table` of ``integrals`` (made here when not given).

    Returns
    -------
    patch : (P',) int
        Surviving patches (indices into ``y0``), in order.
    leaves : (P', T) int
        Their leaves.
    """
    n_trees = forest.n_trees
    patch = np.arange(y0.size)
    leaves = np.zeros((y0.size, n_trees), np.int32)
    total = np.zeros(y0.size)
    need = mean_prob * n_trees - 1e-9
    if table is None:
        table = forest.lookup_table(integrals)
    # trees in groups (2, 3, the rest): fewer numpy calls than one tree at a time, and
    # most patches are dropped after the first group
    bounds = sorted({0, min(2, n_trees), min(5, n_trees), n_trees})
    for lo, hi in itertools.pairwise(bounds):
        got = forest.apply(integrals, y0[patch], x0[patch], trees=np.arange(lo, hi),
                           table=table)
        leaves[patch, lo:hi] = got
        total[patch] += forest.p_head_[got].sum(axis=1)
        patch = patch[total[patch] + (n_trees - hi) >= need]
    return patch, leaves[patch]


def cast_votes(leaves: np.ndarray, forest: HeadPoseForest, centres: np.ndarray,
               cfg: HeadPoseConfig, angle_variances: bool = False) -> tuple[np.ndarray, ...]:
    """Votes of the patches, in patch order then tree order.

    Parameters
    ----------
    leaves : (P, T) int
        Leaf rows per patch and tree.
    centres : (P, 3) float
        3-D point under each patch centre (mm).

    Returns
    -------
    votes : (V, 6) float64
        Head centre (mm) and pitch, yaw, roll (deg).
    traces : (V,) float64
        The voting leaves' traces.
    angle_var : (V, 3) float64
        With ``angle_variances``: the voting leaves' pitch, yaw, roll variances (deg²;
        NaN where the forest does not know them).
    """
    p = forest.p_head_[leaves]
    ok = (p.mean(axis=1, keepdims=True) >= cfg.mean_prob_threshold) \
        & (p >= cfg.prob_threshold) & (forest.trace_[leaves] < cfg.max_variance)
    pi, ti = np.nonzero(ok)                      # row-major: patch order, then tree order
    leaf = leaves[pi, ti]
    votes = forest.mean_[leaf].copy()
    votes[:, :3] += centres[pi]
    if angle_variances:
        angle_var = np.diagonal(forest.cov_[leaf, 1], axis1=1, axis2=2).astype(np.float64)
        return votes, forest.trace_[leaf], angle_var
    return votes, forest.trace_[leaf]


def _cluster_votes(votes: np.ndarray, radius2: float, max_clusters: int) -> list[np.ndarray]:
    """Fanelli's greedy clustering: first cluster within the radius, means every 10 votes."""
    means: list[list[float]] = []
    sums: list[list[float]] = []
    members: list[list[int]] = []
    # plain floats: a few hundred votes and clusters, where numpy calls would dominate
    for i, (x, y, z) in enumerate(votes[:, :3].tolist()):
        for c, (mx, my, mz) in enumerate(means):
            if (x - mx) ** 2 + (y - my) ** 2 + (z - mz) ** 2 < radius2:
                members[c].append(i)
                sums[c] = [sums[c][0] + x, sums[c][1] + y, sums[c][2] + z]
                break
        else:
            if len(means) < max_clusters:
                members.append([i])
                means.append([x, y, z])
                sums.append([x, y, z])
        if i % 10 == 0:
            means = [[v / len(m) for v in s] for s, m in zip(sums, members, strict=True)]
    return [np.array(m, np.int64) for m in members]


def _mean_shift(points: np.ndarray, starts: np.ndarray, radius2: float,
                iterations: int) -> np.ndarray:
    """Mean shift of several starts at once; returns each start's final window (S, n) bool.

    A start stops when it moves less than 1 mm; its window is the one its last mean was
    computed from (as the original).
    """
    centre = starts.copy()
    inside = np.zeros((starts.shape[0], points.shape[0]), bool)
    running = np.ones(starts.shape[0], bool)
    for _ in range(iterations):
        d2 = ((points[None, :, :] - centre[running, None, :]) ** 2).sum(-1)
        win = d2 < radius2
        inside[running] = win
        count = win.sum(1)
        new = (win.astype(np.float64) @ points) / np.maximum(count, 1)[:, None]
        moved2 = ((new - centre[running]) ** 2).sum(1)
        centre[running] = new
        idx = np.flatnonzero(running)
        running[idx[moved2 < 1]] = False
        if not running.any():
            break
    return inside


class _OpenCvRng:
    """OpenCV's ``cv::RNG`` (multiply-with-carry): the original draws its mean-shift seeds
    with ``cv::RNG(100)``; the same draws give the same winners on ties."""

    def __init__(self, seed: int) -> None:
        self.state = seed & 0xFFFFFFFFFFFFFFFF

    def _next(self) -> int:
        self.state = ((self.state & 0xFFFFFFFF) * _CV_RNG_MULTIPLIER
                      + (self.state >> 32)) & 0xFFFFFFFFFFFFFFFF
        return self.state & 0xFFFFFFFF

    def uniform_ints(self, count: int, high: int) -> list[int]:
        """``RNG::fill(UNIFORM, 0, high)`` of ``count`` int32 values (``count`` % 4 == 0)."""
        if high <= 0:
            return [0] * count
        if high & (high - 1):             # not a power of two: one draw per value, modulo
            return [self._next() % high for _ in range(count)]
        mask = high - 1
        if mask < 256:                    # OpenCV's small-range path: 4 values per draw
            out = []
            for _ in range(count // 4):
                t = self._next()
                out += [(t >> shift) & mask for shift in (0, 8, 16, 24)]
            return out
        return [self._next() & mask for _ in range(count)]


def find_heads(votes: np.ndarray, traces: np.ndarray, n_trees: int,
               cfg: HeadPoseConfig, angle_var: np.ndarray | None = None
               ) -> list[HeadEstimate]:
    """Heads from votes: clustering, mean shift from several seeds, vote threshold.

    Parameters
    ----------
    votes : (V, 6) float
        Head centre (mm), pitch, yaw, roll (deg), in casting order.
    traces : (V,) float
        Leaf trace of each vote (for ``keep_share``).
    n_trees : int
        Trees of the forest (the vote threshold scales with it).
    angle_var : (V, 3) float, optional
        Leaf angle variances of the votes (deg²): with ``cfg.angle_floor_deg2 > 0`` and no
        NaN among a head's votes, its angles are their precision-weighted mean.
    """
    if votes.shape[0] == 0:
        return []
    clusters = _cluster_votes(votes, (AVG_FACE_DIAMETER / cfg.cluster_ratio) ** 2,
                              cfg.max_clusters)
    ms_radius2 = (AVG_FACE_DIAMETER / cfg.ms_ratio) ** 2
    rng = _OpenCvRng(100)
    refined: list[np.ndarray] = []
    for members in clusters:
        points = votes[members, :3]
        seeds = rng.uniform_ints(cfg.ms_seeds, members.size)
        starts = points[seeds]
        starts[0] = points.mean(axis=0)      # the first start is the cluster's mean
        inside = _mean_shift(points, starts, ms_radius2, cfg.ms_iterations)
        # the largest window wins; ties keep the later start (the original's ascending
        # sort, then its last element)
        sizes = inside.sum(1)
        best = len(sizes) - 1 - int(np.argmax(sizes[::-1]))
        refined.append(members[inside[best]])
    threshold = int(np.rint(cfg.head_threshold * n_trees / cfg.stride ** 2))
    order = sorted(range(len(refined)), key=lambda c: refined[c].size, reverse=True)
    heads = []
    for c in order[:cfg.max_heads]:
        chosen = refined[c]
        if chosen.size < threshold or chosen.size == 0:
            break
        if cfg.keep_share < 1:
            keep = max(1, round(cfg.keep_share * chosen.size))
            chosen = chosen[np.argsort(traces[chosen], kind="stable")[:keep]]
        mean = votes[chosen].mean(axis=0)
        if angle_var is not None and cfg.angle_floor_deg2 > 0:
            var = angle_var[chosen]
            if not np.isnan(var).any():
                weight = 1.0 / (var + cfg.angle_floor_deg2)
                mean[3:] = (votes[chosen, 3:] * weight).sum(axis=0) / weight.sum(axis=0)
        heads.append(HeadEstimate(mean[:3], mean[3:], int(refined[c].size)))
    return heads
