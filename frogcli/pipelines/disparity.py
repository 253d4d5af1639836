"""Disparity of stereo pairs on disk: rectify (or check rectification), match, write.

Per pair this writes the left disparity as PFM (float32 px, Middlebury orientation, ``inf``
where invalid), a colourised PNG with a legend, and with ``depth`` the metric depth as a
16-bit PNG in millimetres (0 where unknown).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from frogcli.errors import ConfigError, DataError
from frogcli.geometry.disparity import DisparityConfig, compute_disparity
from frogcli.geometry.rig import StereoRig
from frogcli.io.atomic import atomic_dir, atomic_path, check_writable
from frogcli.io.images import read_image, write_image
from frogcli.io.pfm import write_pfm
from frogcli.io.stereo import find_stereo_pairs
from frogcli.pipelines.rectify import Rectifier

ROW_MISMATCH_PX = 1.5


@dataclass(frozen=True)
class DisparityResult:
    """One pair's disparity and what was written.

    Attributes
    ----------
    name : str
    seconds : float
        The disparity computation alone (no reading, rectifying or writing).
    method : str
    shape : (int, int)
        ``(H, W)``.
    pfm, png : Path
    depth : Path or None
    row_offset : float or None
        Median vertical offset (px) of matched features between the two images as given
        (``--rectified`` only); large values mean the pair is not rectified.
    """

    name: str
    seconds: float
    method: str
    shape: tuple[int, int]
    pfm: Path
    png: Path
    depth: Path | None
    row_offset: float | None = None


def row_offset(left: np.ndarray, right: np.ndarray, max_features: int = 1500) -> float | None:
    """Median ``|y_left - y_right|`` (px) of ORB matches; ``None`` with too few matches."""
    gray_l = left if left.ndim == 2 else cv2.cvtColor(left, cv2.COLOR_BGR2GRAY)
    gray_r = right if right.ndim == 2 else cv2.cvtColor(right, cv2.COLOR_BGR2GRAY)
    orb = cv2.ORB_create(max_features)
    kl, dl = orb.detectAndCompute(gray_l, None)
    kr, dr = orb.detectAndCompute(gray_r, None)
    if dl is None or dr is None or len(kl) < 8 or len(kr) < 8:
        return None
    matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(dl, dr)
    if len(matches) < 8:
        return None
    dy = np.array([kl[m.queryIdx].pt[1] - kr[m.trainIdx].pt[1] for m in matches])
    return float(np.median(np.abs(dy)))


def colourise(disparity: np.ndarray, max_disparity: float | None = None) -> np.ndarray:
    """BGR image of a disparity map (turbo colours, black where invalid) with a legend bar.

    Parameters
    ----------
    disparity : (H, W) float32
        px, ``inf`` where invalid.
    max_disparity : float, optional
        Top of the colour scale (default: the largest valid disparity).

    Returns
    -------
    (H + legend, W, 3) uint8
    """
    valid = np.isfinite(disparity)
    top = float(max_disparity) if max_disparity else (
        float(disparity[valid].max()) if valid.any() else 1.0)
    top = max(top, 1e-6)
    scaled = np.clip(np.where(valid, disparity, 0) / top * 255.0, 0, 255).astype(np.uint8)
    image = cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO)
    image[~valid] = 0
    h, w = disparity.shape
    bar_h = max(24, h // 20)
    legend = np.full((bar_h * 2, w, 3), 255, np.uint8)
    ramp = np.linspace(0, 255, max(w - 20, 2)).astype(np.uint8)[None, :]
    legend[4:bar_h, 10:10 + ramp.shape[1]] = cv2.applyColorMap(
        np.repeat(ramp, bar_h - 4, axis=0), cv2.COLORMAP_TURBO)
    font_scale = max(0.35, bar_h / 48)
    for frac in np.linspace(0, 1, 5):
        x = int(10 + frac * (ramp.shape[1] - 1))
        label = f"{frac * top:.0f}" + (" px" if frac == 1 else "")
        (tw, _), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, font_scale, 1)
        x_text = int(np.clip(x - tw // 2, 0, w - tw))
        cv2.putText(legend, label, (x_text, bar_h * 2 - 6), cv2.FONT_HERSHEY_SIMPLEX,
                    font_scale, (0, 0, 0), 1, cv2.LINE_AA)
    legend[bar_h:bar_h + 3, 10:10 + ramp.shape[1]] = 0
    return np.vstack([image, legend])


def depth_mm(disparity: np.ndarray, focal_px: float, baseline_m: float) -> np.ndarray:
    """Metric depth ``f * B / d`` in mm as uint16 (0 where invalid or beyond 65.535 m)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = focal_px * baseline_m * 1000.0 / disparity
    ok = np.isfinite(depth) & (disparity > 0) & (depth < 65535.5)
    return np.where(ok, np.rint(depth), 0).astype(np.uint16)


def _outputs(pfm: Path, depth: bool) -> tuple[Path, Path, Path | None]:
    return pfm, pfm.with_suffix(".png"), (pfm.with_suffix(".depth.png") if depth else None)


class PairMatcher:
    """Rectifies (with a rig) or checks (``rectified``) a pair, then computes its disparity."""

    def __init__(self, config: DisparityConfig, rig: StereoRig | None, rectified: bool,
                 depth: bool) -> None:
        if not rectified and rig is None:
            raise ConfigError("frog disparity needs --rig to rectify the pairs, or "
                              "--rectified when they already are")
        if depth and rig is None:
            raise ConfigError("--depth needs --rig (focal length and baseline)")
        self.config = config
        self.rig = rig
        self.rectified = rectified
        self.depth = depth
        self.rectifier = Rectifier(rig) if rig is not None else None

    def __call__(self, left_path: Path, right_path: Path
                 ) -> tuple[np.ndarray, float, float | None]:
        """``(disparity, seconds, row_offset)`` of one pair (files read here)."""
        left, right = read_image(left_path), read_image(right_path)
        if left.shape != right.shape:
            raise DataError(f"{left_path} is {left.shape[1]}x{left.shape[0]} but {right_path} "
                            f"is {right.shape[1]}x{right.shape[0]}: give the two images of "
                            "one pair")
        if self.rectifier is not None:
            self.rectifier.check(left, str(left_path))
        offset = None
        if self.rectified:
            offset = row_offset(left, right)
        elif self.rectifier is not None:
            left, right = self.rectifier(left, right)
        start = time.perf_counter()
        disparity = compute_disparity(left, right, self.config)
        return disparity, time.perf_counter() - start, offset

    def write(self, disparity: np.ndarray, pfm: Path, force: bool) -> None:
        """Write ``pfm``, its colour PNG and (with ``depth``) its depth PNG beside it."""
        pfm, png, depth = _outputs(pfm, self.depth)
        write_pfm(pfm, disparity, force)
        with atomic_path(png, force) as tmp:
            write_image(tmp, colourise(disparity, self.config.max_disparity))
        if depth is not None and self.rig is not None:
            with atomic_path(depth, force) as tmp:
                write_image(tmp, depth_mm(disparity, float(self.rig.P1[0, 0]),
                                          self.rig.baseline))


def disparity_pair(left: Path, right: Path, out_pfm: Path, config: DisparityConfig,
                   rig: StereoRig | None = None, rectified: bool = True, depth: bool = False,
                   force: bool = False) -> DisparityResult:
    """Disparity of one pair written to ``out_pfm`` (and ``.png``, ``.depth.png`` beside it).

    Raises
    ------
    DataError, ConfigError, OutputExistsError
        Nothing is written then.
    """
    out_pfm = Path(out_pfm)
    if out_pfm.suffix.lower() != ".pfm":
        raise ConfigError(f"-o {out_pfm}: the single-pair output must end in .pfm")
    matcher = PairMatcher(config, rig, rectified, depth)
    outputs = [p for p in _outputs(out_pfm, depth) if p is not None]
    for path in outputs:
        check_writable(path, force)
    disparity, seconds, offset = matcher(Path(left), Path(right))
    existed = {path: path.exists() for path in outputs}
    try:
        matcher.write(disparity, out_pfm, force)
    except BaseException:
        # Each file is atomic; remove the new ones so no incomplete set is left.
        for path in outputs:
            if path.exists() and not existed[path]:
                path.unlink()
        raise
    pfm, png, depth_path = _outputs(out_pfm, depth)
    return DisparityResult(Path(left).stem, seconds, config.method,
                           (int(disparity.shape[0]), int(disparity.shape[1])), pfm, png,
                           depth_path, offset)


def disparity_folder(stereo_dir: Path, out_dir: Path, config: DisparityConfig,
                     rig: StereoRig | None = None, rectified: bool = False,
                     depth: bool = False, force: bool = False,
                     progress: Callable[[int, int], None] | None = None
                     ) -> list[DisparityResult]:
    """Disparity of every pair of ``stereo_dir`` into ``out_dir/NAME.pfm`` (+ ``.png``).

    ``out_dir`` appears whole or not at all (a temporary folder renamed at the end).
    """
    pairs = find_stereo_pairs(stereo_dir).pairs
    matcher = PairMatcher(config, rig, rectified, depth)
    results: list[DisparityResult] = []
    with atomic_dir(out_dir, force) as tmp:
        for i, pair in enumerate(pairs):
            disparity, seconds, offset = matcher(pair.left, pair.right)
            rel = Path(pair.name).with_suffix(".pfm")
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            matcher.write(disparity, tmp / rel, force=False)
            pfm, png, depth_path = _outputs(out_dir / rel, depth)
            results.append(DisparityResult(pair.name, seconds, config.method,
                                           (int(disparity.shape[0]), int(disparity.shape[1])),
                                           pfm, png, depth_path, offset))
            if progress is not None:
                progress(i + 1, len(pairs))
    return results


def rectification_offsets(stereo_dir: Path, max_pairs: int | None = None
                          ) -> dict[str, float | None]:
    """Median row offset (px) of matched features per pair of ``stereo_dir``.

    For pairs said to be rectified: an offset above :data:`ROW_MISMATCH_PX` means they are
    not. ``None`` where too few features matched.
    """
    pairs = find_stereo_pairs(stereo_dir).pairs
    if max_pairs is not None:
        pairs = pairs[:max(1, max_pairs)]
    return {p.name: row_offset(read_image(p.left), read_image(p.right)) for p in pairs}
