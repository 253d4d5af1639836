"""Training patches of the head-pose forest, stored compactly.

A patch is not kept as pixels or integral images (52 KB at 80 × 80 px) but as the mean depth
of each rectangle of the forest's test pool (:func:`rect_pool`), in 1/16 mm as uint16: 4 KB
for 2048 rectangles, so hundreds of thousands of patches from thousands of renders fit in a
few GB, and a node's test (a pair of pool rectangles) costs two look-ups per patch.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from frogcli.errors import DataError
from frogcli.features.depth import Integrals, random_rects, rect_means
from frogcli.models.headpose.config import ForestConfig

#: Pool means are stored in 1/MEAN_SCALE mm (uint16: depths up to 4095 mm).
MEAN_SCALE = 16
_POOL_STREAM = 1_000_003  # the pool's random stream, apart from the trees' (seed, t)


def rect_pool(config: ForestConfig) -> np.ndarray:
    """The forest's pool of test rectangles: (pool, 4) int64 ``x, y, w, h`` (px)."""
    rng = np.random.default_rng([config.seed, _POOL_STREAM])
    return random_rects(rng, config.pool, config.patch, config.max_rect)


@dataclass(frozen=True)
class PatchSet:
    """Training patches.

    Attributes
    ----------
    rects : (R, 4) int64
        The test pool the means are of (``x, y, w, h`` px from the patch's corner).
    means : (N, R) uint16
        Mean depth over the valid pixels of each pool rectangle (1/16 mm; 0: none valid).
    is_head : (N,) bool
        The patch centre is on the head.
    offsets : (N, 3) float32
        Head centre minus the patch centre's 3-D point (mm); meaningful for head patches.
    angles : (N, 3) float32
        Head pitch, yaw, roll (degrees).
    """

    rects: np.ndarray
    means: np.ndarray
    is_head: np.ndarray
    offsets: np.ndarray
    angles: np.ndarray

    def __len__(self) -> int:
        return int(self.is_head.shape[0])


def sample_patches(depth: np.ndarray, fx: float, fy: float, cx: float, cy: float,
                   center_mm: np.ndarray, angles_deg: np.ndarray,
                   head_mask: np.ndarray | None, rng: np.random.Generator, n_head: int,
                   n_other: int, rects: np.ndarray, patch: int = 80,
                   max_depth_mm: float = 2000.0, head_radius_mm: float = 100.0) -> PatchSet:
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
    rects : (R, 4) int
        The test pool (:func:`rect_pool`).

    Returns
    -------
    PatchSet of ``<= n_head + n_other`` patches.

    Raises
    ------
    DataError
        ``max_depth_mm`` beyond what the uint16 means hold.
    """
    if max_depth_mm * MEAN_SCALE > np.iinfo(np.uint16).max + 1:
        raise DataError(f"max_depth_mm {max_depth_mm} is beyond the "
                        f"{(np.iinfo(np.uint16).max + 1) // MEAN_SCALE} mm training patches "
                        "hold")
    z = depth.astype(np.float64)
    z[(z <= 0) | (z >= max_depth_mm)] = 0
    h, w = z.shape
    half = patch // 2
    valid = np.zeros((h, w), bool)
    valid[half:h - (patch - half), half:w - (patch - half)] = True
    valid &= z > 0
    if head_mask is None:
        v, u = np.mgrid[0:h, 0:w]
        pts = np.stack([z * (u - cx) / fx, z * (v - cy) / fy, z], axis=-1)
        head_mask = np.linalg.norm(pts - center_mm, axis=-1) < head_radius_mm
    picks = []
    for want, mask in ((n_head, valid & head_mask), (n_other, valid & ~head_mask)):
        cand = np.flatnonzero(mask)
        if cand.size and want > 0:
            picks.append(rng.choice(cand, size=min(want, cand.size), replace=False))
    flat = np.concatenate(picks) if picks else np.zeros(0, np.int64)
    pv, pu = np.divmod(flat, w)
    count = cv2.integral((z > 0).astype(np.uint8), sdepth=cv2.CV_64F)
    y0, x0 = pv - half, pu - half
    filled = (count[y0 + patch, x0 + patch] - count[y0, x0 + patch] - count[y0 + patch, x0]
              + count[y0, x0])
    enough = filled > (patch * patch) // 10
    pv, pu, y0, x0 = pv[enough], pu[enough], y0[enough], x0[enough]
    means = rect_means(Integrals(cv2.integral(z)[None], count[None]), y0, x0, rects)
    zc = z[pv, pu]
    pts = np.stack([zc * (pu - cx) / fx, zc * (pv - cy) / fy, zc], axis=1)
    offsets = (np.asarray(center_mm, np.float64) - pts).astype(np.float32)
    angles = np.broadcast_to(np.asarray(angles_deg, np.float32), offsets.shape).copy()
    return PatchSet(np.asarray(rects, np.int64),
                    np.rint(MEAN_SCALE * means).astype(np.uint16), head_mask[pv, pu],
                    offsets, angles)


def concat_patches(sets: list[PatchSet]) -> PatchSet:
    """One PatchSet of several (the same test pool).

    Raises
    ------
    DataError
        Sets of different pools, or no set.
    """
    if not sets:
        raise DataError("no training patches to join")
    rects = sets[0].rects
    if any(s.rects.shape != rects.shape or not np.array_equal(s.rects, rects) for s in sets):
        raise DataError("training patches of different test pools cannot be joined")
    return PatchSet(rects, np.concatenate([s.means for s in sets]),
                    np.concatenate([s.is_head for s in sets]),
                    np.concatenate([s.offsets for s in sets]),
                    np.concatenate([s.angles for s in sets]))
