"""Regions of interest of the pedestrian pipeline: people standing on the ground plane.

A grid of foot depths (``Z``, camera frame, metres) × person heights is laid over the floor;
for each pair the classifier window of a person of that height with the feet at that depth
is placed at every column of the image. Windows are grouped by *scale level*: a level is one
image scaling ``s`` (window height / model height, a geometric series) at which its windows
are exactly the model size (48×96), so one HOG pass per level serves all of them, and window
origins lie on the level's 8 px block grid (the HOG block stride) so that a window's
descriptor is a slice of the level's block grid.

Each ROI keeps its depth level: the depth-support filter (:mod:`frogcli.features.support`)
checks that enough pixels of its person box have the disparity of that depth. A window that
several (depth, height) pairs share is classified once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frogcli.errors import ConfigError
from frogcli.features.hog import WindowConvention
from frogcli.geometry.ground import GroundPlane


@dataclass(frozen=True)
class RoiConfig:
    """How ROIs are laid on the ground plane (``configs/run.yaml``, section ``rois``).

    Attributes
    ----------
    depth_min_m, depth_max_m : float
        Nearest and farthest foot depth (m).
    depths : int
        Depth levels between them.
    depth_spacing : {"log", "linear"}
        Geometric spacing keeps the step a constant share of the depth (46 levels over
        2-25 m: 5.8 %), so near and far people are sampled alike.
    height_min_m, height_max_m : float
        Shortest and tallest person (m).
    heights : int
        Person heights between them.
    scale_step : float
        Ratio of consecutive scale levels (window heights). Windows of pairs whose exact
        height falls between two levels take the nearer one (at most half a step off).
    block_stride : int
        Grid step (px of a level image) of window origins: the HOG block stride, so a
        window's descriptor is cut from the level's block grid.
    max_outside : float
        Share of a window's height allowed past the image's top or bottom border (the
        level image is padded there by replication): a near person's window outgrows the
        image, whose head or feet (with the window's margins) leave it first.
    max_outside_x : float
        Share of a window's width allowed past the image's left or right border (padded
        the same way): people walking in or out at the sides are partly in view (0.5: up
        to the window's centre, about half the person).
    box_aspect : float
        Width / height of a person's box (the MOTChallenge ground truth averages 0.41).
    """

    depth_min_m: float = 2.0
    depth_max_m: float = 25.0
    depths: int = 46
    depth_spacing: str = "log"
    height_min_m: float = 1.2
    height_max_m: float = 2.0
    heights: int = 16
    scale_step: float = 1.06
    block_stride: int = 8
    max_outside: float = 0.15
    max_outside_x: float = 0.5
    box_aspect: float = 0.41

    def __post_init__(self) -> None:
        if not 0 < self.depth_min_m < self.depth_max_m:
            raise ConfigError(f"rois.depth_min_m {self.depth_min_m} and depth_max_m "
                              f"{self.depth_max_m}: need 0 < min < max")
        if not 0 < self.height_min_m <= self.height_max_m:
            raise ConfigError(f"rois.height_min_m {self.height_min_m} and height_max_m "
                              f"{self.height_max_m}: need 0 < min <= max")
        if self.depths < 1 or self.heights < 1:
            raise ConfigError("rois.depths and rois.heights must be at least 1")
        if self.depth_spacing not in ("log", "linear"):
            raise ConfigError(f"rois.depth_spacing {self.depth_spacing!r}: use log or linear")
        if self.scale_step <= 1.0:
            raise ConfigError(f"rois.scale_step {self.scale_step}: must be above 1, e.g. 1.06")
        if not 0 <= self.max_outside < 0.5:
            raise ConfigError(f"rois.max_outside {self.max_outside}: expected 0..0.5")
        if not 0 <= self.max_outside_x <= 0.5:
            raise ConfigError(f"rois.max_outside_x {self.max_outside_x}: expected 0..0.5")

    def depth_levels(self) -> np.ndarray:
        """(depths,) foot depths (m)."""
        if self.depth_spacing == "log":
            return np.geomspace(self.depth_min_m, self.depth_max_m, self.depths)
        return np.linspace(self.depth_min_m, self.depth_max_m, self.depths)

    def height_levels(self) -> np.ndarray:
        """(heights,) person heights (m)."""
        return np.linspace(self.height_min_m, self.height_max_m, self.heights)


@dataclass(frozen=True)
class RoiGrid:
    """The ROIs of one camera and ground plane (computed once per run).

    Windows are in level coordinates: level ``l`` is the image scaled by ``1 / scales[l]``;
    a window's top-left corner is ``(x0, y0)`` there (multiples of the block stride; a
    window may leave the image's top or bottom by ``max_outside`` of its height: the level
    image is padded), its size the model's. In the input image the window is
    ``scale × (x0, y0, W, H)``.

    Attributes
    ----------
    scales : (L,) float
        Window height / model height of each level.
    window_level, window_x0, window_y0 : (M,) int
        The distinct windows.
    roi_window : (N,) int
        Window of each ROI.
    roi_depth : (N,) int
        Depth level of each ROI (index into ``depths_m``).
    roi_box : (N, 4) float
        The person box ``[x, y, w, h]`` (input px) whose depth support is checked.
    depths_m, heights_m : arrays
        The depth and height levels.
    window : WindowConvention
    image_size : (int, int)
        ``(width, height)`` of the input image (px).
    """

    scales: np.ndarray
    window_level: np.ndarray
    window_x0: np.ndarray
    window_y0: np.ndarray
    roi_window: np.ndarray
    roi_depth: np.ndarray
    roi_box: np.ndarray
    depths_m: np.ndarray
    heights_m: np.ndarray
    window: WindowConvention
    image_size: tuple[int, int]

    @property
    def n_windows(self) -> int:
        return int(self.window_level.size)

    def window_boxes(self, index: np.ndarray | None = None) -> np.ndarray:
        """``(K, 4)`` windows ``[x, y, w, h]`` in input px (all, or those of ``index``)."""
        idx = np.arange(self.n_windows) if index is None else np.asarray(index, int)
        s = self.scales[self.window_level[idx]]
        return np.stack([self.window_x0[idx] * s, self.window_y0[idx] * s,
                         self.window.width * s, self.window.height * s], axis=1)


def person_box(windows: np.ndarray, window: WindowConvention, aspect: float) -> np.ndarray:
    """The person's box ``[x, y, w, h]`` (feet to head) of classifier windows ``(N, 4)``.

    The person is ``person_fraction`` of the window's height, centred in it.
    """
    windows = np.asarray(windows, np.float64).reshape(-1, 4)
    h = windows[:, 3] * window.person_fraction
    cx = windows[:, 0] + windows[:, 2] / 2
    top = windows[:, 1] + (windows[:, 3] - h) / 2
    return np.stack([cx - aspect * h / 2, top, aspect * h, h], axis=1)


def window_of_box(boxes: np.ndarray, window: WindowConvention) -> np.ndarray:
    """The classifier window ``[x, y, w, h]`` of person boxes ``(N, 4)`` (inverse of
    :func:`person_box` for the window's 1:2 shape)."""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    wh = boxes[:, 3] / window.person_fraction
    cx = boxes[:, 0] + boxes[:, 2] / 2
    top = boxes[:, 1] - (wh - boxes[:, 3]) / 2
    return np.stack([cx - wh / 4, top, wh / 2, wh], axis=1)


def ground_rois(plane: GroundPlane, image_size: tuple[int, int], config: RoiConfig,
                window: WindowConvention | None = None) -> RoiGrid:
    """ROIs of people standing on ``plane`` in an image of ``image_size`` px.

    For every depth level and person height, windows are placed at every block-stride
    column of the level image whose scale is nearest to that person's window; the foot and
    head rows come from ``plane.row_of_person`` at the lateral position of each column, so a
    rolled or pitched camera is handled exactly. Windows more than ``max_outside`` past the
    image's top or bottom are left out, as are people whose feet are above the horizon.

    Raises
    ------
    ConfigError
        No ROI fits the image (a ground plane of another camera, or depths out of view).
    """
    window = window or WindowConvention()
    cam = plane.camera
    width, height = int(image_size[0]), int(image_size[1])
    depths = config.depth_levels()
    heights = config.height_levels()
    stride = int(config.block_stride)
    levels: dict[int, float] = {}
    rows_w: list[np.ndarray] = []  # (level, x0, y0, depth index, box x, y, w, h)
    for k, z in enumerate(depths):
        # Window height of each person height at the image centre picks the level.
        foot_c, head_c = plane.row_of_person(heights, np.full_like(heights, z), 0.0)
        person_c = foot_c - head_c
        ok = np.isfinite(person_c) & (person_c > 0)
        for j in np.flatnonzero(ok):
            wh = person_c[j] / window.person_fraction
            level = int(np.round(np.log(wh / window.height) / np.log(config.scale_step)))
            s = float(config.scale_step ** level)
            levels[level] = s
            level_w = width / s
            side = int(config.max_outside_x * window.width) // stride * stride
            x0 = np.arange(-side, int(level_w) - window.width + side + 1, stride,
                           dtype=np.float64)
            if x0.size == 0:
                continue
            u = (x0 + window.width / 2) * s
            x_m = (u - cam.cx) * z / cam.focal_px
            foot, head = plane.row_of_person(np.full_like(u, heights[j]),
                                             np.full_like(u, z), x_m)
            person = foot - head
            win_h = window.height * s
            bottom = foot + (win_h - person) / 2  # the person centred in the window
            y0 = np.round((bottom / s - window.height) / stride) * stride
            margin = config.max_outside * window.height
            inside = (np.isfinite(y0) & (person > 0) & (y0 >= -margin)
                      & (y0 + window.height <= height / s + margin))
            if not inside.any():
                continue
            bx = u[inside] - config.box_aspect * person[inside] / 2
            rows_w.append(np.stack([np.full(inside.sum(), level), x0[inside], y0[inside],
                                    np.full(inside.sum(), k), bx, head[inside],
                                    config.box_aspect * person[inside], person[inside]],
                                   axis=1))
    if not rows_w:
        raise ConfigError(f"no region of interest fits a {width}x{height} image with this "
                          f"ground plane (depths {config.depth_min_m:g}-{config.depth_max_m:g}"
                          " m): check that the ground belongs to this camera")
    rows = np.concatenate(rows_w)
    # One ROI per (window, depth level): heights that snap to the same window merge; the
    # support box is their mean.
    key_w = rows[:, :3].astype(np.int64)
    sorted_levels = sorted(levels)
    level_index = {lv: i for i, lv in enumerate(sorted_levels)}
    key_w[:, 0] = [level_index[int(v)] for v in key_w[:, 0]]
    windows, roi_window = np.unique(key_w, axis=0, return_inverse=True)
    roi_window = roi_window.ravel()
    roi_key = np.stack([roi_window, rows[:, 3].astype(np.int64)], axis=1)
    rois, inverse = np.unique(roi_key, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    counts = np.bincount(inverse, minlength=len(rois)).astype(np.float64)
    boxes = np.stack([np.bincount(inverse, rows[:, 4 + c], len(rois)) for c in range(4)],
                     axis=1) / counts[:, None]
    return RoiGrid(
        scales=np.array([levels[lv] for lv in sorted_levels]),
        window_level=windows[:, 0].astype(np.int32), window_x0=windows[:, 1].astype(np.int32),
        window_y0=windows[:, 2].astype(np.int32),
        roi_window=rois[:, 0].astype(np.int32), roi_depth=rois[:, 1].astype(np.int32),
        roi_box=boxes, depths_m=depths, heights_m=heights, window=window,
        image_size=(width, height))
