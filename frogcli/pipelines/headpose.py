"""Head pose from one depth frame: patches at a stride -> forest -> votes -> clusters ->
mean shift -> heads.

The stages follow Fanelli's ``CRForestEstimator`` (the one shipped with the DAGM 2011
trees), so that his forest run here gives his numbers:

1. depth (mm) beyond ``max_depth_mm`` is dropped; each pixel's 3-D point is
   ``z (u - cx) / fx, z (v - cy) / fy, z`` (mm);
2. patches of the forest's size start at every ``stride`` px inside the bounding box of the
   valid pixels (grown by half a patch), and are kept when their centre pixel has depth and
   more than a tenth of their pixels do;
3. all patches go through all trees together (:meth:`HeadPoseForest.apply`);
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
   its cluster's votes, or of the ``keep_share`` of them with the smallest leaf trace.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from frogcli.errors import ConfigError
from frogcli.features.depth import integral_images, patch_valid_counts
from frogcli.io.biwi import DepthIntrinsics, check_depth_image
from frogcli.models.headpose import HeadPoseForest

#: Fanelli's average face diameter (mm): the clustering and mean-shift radii are fractions.
AVG_FACE_DIAMETER = 236.4
_CV_RNG_MULTIPLIER = 4164903690


@dataclass(frozen=True)
class HeadPoseConfig:
    """Inference settings (defaults: Fanelli's ``config.txt`` and code).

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
    """

    stride: int = 8
    max_depth_mm: float = 1300.0
    max_variance: float = 500.0
    prob_threshold: float = 1.0
    mean_prob_threshold: float = 0.9
    cluster_ratio: float = 1.4
    ms_ratio: float = 5.0
    head_threshold: float = 400.0
    ms_iterations: int = 10
    ms_seeds: int = 8
    max_clusters: int = 20
    max_heads: int = 1
    keep_share: float = 1.0

    def check(self) -> None:
        """Raise :class:`ConfigError` on values that cannot run."""
        if self.stride < 1:
            raise ConfigError(f"stride {self.stride} must be at least 1 px")
        if not 0 < self.keep_share <= 1:
            raise ConfigError(f"keep_share {self.keep_share} must be in (0, 1]")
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


def points_3d(depth: np.ndarray, intr: DepthIntrinsics, max_depth_mm: float) -> np.ndarray:
    """The (H, W, 3) float32 points (mm) of a depth image; 0 where there is no depth."""
    z = depth.astype(np.float32)
    z[(z <= 0) | (z >= max_depth_mm)] = 0
    v, u = np.mgrid[0:depth.shape[0], 0:depth.shape[1]].astype(np.float32)
    return np.stack([z * (u - intr.cx) / intr.fx, z * (v - intr.cy) / intr.fy, z], axis=2)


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
    xyz = points_3d(depth, intr, cfg.max_depth_mm)
    z = xyz[..., 2]
    integrals = integral_images(z.astype(np.float64))
    y0, x0 = patch_grid(z, pw, ph, cfg.stride)
    keep = z[y0 + ph // 2, x0 + pw // 2] > 0
    y0, x0 = y0[keep], x0[keep]
    keep = patch_valid_counts(integrals, y0, x0, pw, ph) > (pw * ph) // 10
    y0, x0 = y0[keep], x0[keep]
    t1 = time.perf_counter()
    leaves = forest.apply(integrals, y0, x0)                         # (P, T)
    t2 = time.perf_counter()
    votes, traces = cast_votes(leaves, forest, xyz[y0 + ph // 2, x0 + pw // 2], cfg)
    t3 = time.perf_counter()
    heads = find_heads(votes, traces, forest.n_trees, cfg)
    t4 = time.perf_counter()
    ms = {"prepare": t1 - t0, "forest": t2 - t1, "votes": t3 - t2, "cluster": t4 - t3,
          "total": t4 - t0}
    return FrameEstimate(heads, int(y0.size), int(votes.shape[0]),
                         {k: 1000.0 * v for k, v in ms.items()})


def cast_votes(leaves: np.ndarray, forest: HeadPoseForest, centres: np.ndarray,
               cfg: HeadPoseConfig) -> tuple[np.ndarray, np.ndarray]:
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
    """
    p = forest.p_head_[leaves]
    ok = (p.mean(axis=1, keepdims=True) >= cfg.mean_prob_threshold) \
        & (p >= cfg.prob_threshold) & (forest.trace_[leaves] < cfg.max_variance)
    pi, ti = np.nonzero(ok)                      # row-major: patch order, then tree order
    leaf = leaves[pi, ti]
    votes = forest.mean_[leaf].copy()
    votes[:, :3] += centres[pi]
    return votes, forest.trace_[leaf]


def _cluster_votes(votes: np.ndarray, radius2: float, max_clusters: int) -> list[np.ndarray]:
    """Fanelli's greedy clustering: first cluster within the radius, means every 10 votes."""
    means = np.zeros((max_clusters, 3))
    sums = np.zeros((max_clusters, 3))
    counts = np.zeros(max_clusters, np.int64)
    members: list[list[int]] = []
    n = 0
    for i, point in enumerate(votes[:, :3]):
        if n:
            d2 = ((means[:n] - point) ** 2).sum(axis=1)
            hit = np.flatnonzero(d2 < radius2)
        else:
            hit = np.zeros(0, np.int64)
        if hit.size:
            c = int(hit[0])
            members[c].append(i)
            sums[c] += point
            counts[c] += 1
        elif n < max_clusters:
            members.append([i])
            means[n] = point
            sums[n] = point
            counts[n] = 1
            n += 1
        if i % 10 == 0 and n:
            means[:n] = sums[:n] / counts[:n, None]
    return [np.array(m, np.int64) for m in members]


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
               cfg: HeadPoseConfig) -> list[HeadEstimate]:
    """Heads from votes: clustering, mean shift from several seeds, vote threshold.

    Parameters
    ----------
    votes : (V, 6) float
        Head centre (mm), pitch, yaw, roll (deg), in casting order.
    traces : (V,) float
        Leaf trace of each vote (for ``keep_share``).
    n_trees : int
        Trees of the forest (the vote threshold scales with it).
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
        best: np.ndarray | None = None
        for s, seed in enumerate(seeds):
            centre = points.mean(axis=0) if s == 0 else points[seed]
            inside = np.zeros(members.size, bool)
            for _ in range(cfg.ms_iterations):
                inside = ((points - centre) ** 2).sum(axis=1) < ms_radius2
                new = points[inside].mean(axis=0) if inside.any() else np.zeros(3)
                moved2 = float(((new - centre) ** 2).sum())
                centre = new
                if moved2 < 1:
                    break
            # ties keep the later seed, as the original's ascending sort then last element
            if best is None or inside.sum() >= best.size:
                best = members[inside]
        refined.append(best)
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
        heads.append(HeadEstimate(mean[:3], mean[3:], int(refined[c].size)))
    return heads
