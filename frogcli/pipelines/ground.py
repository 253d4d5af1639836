"""Finding the ground plane of a rig (from floor markers or from the disparity of pairs) or of
a single camera (from floor markers with their floor positions, or from the people walking on
it)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from frogcli.errors import ConfigError, DataError
from frogcli.evaluation.mot import read_mot
from frogcli.geometry.camera import MonoCamera
from frogcli.geometry.disparity import DisparityConfig, compute_disparity
from frogcli.geometry.ground import (
    GroundCamera,
    GroundConfig,
    GroundPlane,
    draw_grid,
    ground_from_disparity,
    ground_from_floor_points,
    ground_from_markers,
)
from frogcli.geometry.ground_people import ground_from_people
from frogcli.geometry.rig import StereoRig
from frogcli.io.atomic import atomic_path, check_writable
from frogcli.io.ground import read_markers, write_ground
from frogcli.io.images import read_image, write_image
from frogcli.io.stereo import find_stereo_pairs
from frogcli.pipelines.rectify import Rectifier


@dataclass(frozen=True)
class GroundRun:
    """A ground plane, the image it was seen in (rectified left, or undistorted for a single
    camera: for the preview) and what was used."""

    plane: GroundPlane
    left: np.ndarray | None
    provenance: dict


def _rectified_frames(rig: StereoRig, stereo_dir: Path, rectified: bool, max_frames: int,
                      disparity_config: DisparityConfig,
                      progress: Callable[[int, int], None] | None
                      ) -> tuple[list[np.ndarray], list[np.ndarray], list[str]]:
    pairs = find_stereo_pairs(stereo_dir).pairs[:max(1, max_frames)]
    rectifier = Rectifier(rig)
    lefts, maps = [], []
    for i, pair in enumerate(pairs):
        left, right = read_image(pair.left), read_image(pair.right)
        rectifier.check(left, str(pair.left))
        rectifier.check(right, str(pair.right))
        if not rectified:
            left, right = rectifier(left, right)
        lefts.append(left)
        maps.append(compute_disparity(left, right, disparity_config))
        if progress is not None:
            progress(i + 1, len(pairs))
    return lefts, maps, [p.name for p in pairs]


def _sample(disparity: np.ndarray, points: np.ndarray, window: int) -> np.ndarray:
    """Median valid disparity in a ``window`` square around each ``(u, v)`` (NaN if none)."""
    h, w = disparity.shape
    r = max(0, window // 2)
    out = np.full(points.shape[0], np.nan)
    for i, (u, v) in enumerate(np.rint(points).astype(int)):
        if not (0 <= u < w and 0 <= v < h):
            continue
        patch = disparity[max(0, v - r):v + r + 1, max(0, u - r):u + r + 1]
        patch = patch[np.isfinite(patch) & (patch > 0)]
        if patch.size:
            out[i] = float(np.median(patch))
    return out


def find_ground(rig: StereoRig, config: GroundConfig, disparity_config: DisparityConfig,
                markers: Path | None = None, stereo_dir: Path | None = None,
                rectified: bool = False, max_frames: int = 10, seed: int = 0,
                progress: Callable[[int, int], None] | None = None) -> GroundRun:
    """The floor plane of ``rig`` from markers and/or the disparity of stereo pairs.

    Parameters
    ----------
    rig : StereoRig
    config : GroundConfig
    disparity_config : DisparityConfig
    markers : Path, optional
        ``markers.yaml`` (see :mod:`frogcli.io.ground`); markers without floor positions are
        triangulated from the first pair's disparity.
    stereo_dir : Path, optional
        Pairs of the rig (raw, or already rectified with ``rectified``).
    max_frames : int
        Pairs used from ``stereo_dir`` (the first ones).
    seed : int
        Seed of the robust fit.

    Raises
    ------
    ConfigError
        Neither input given, or markers that need a disparity without ``stereo_dir``.
    DataError
        Bad files, sizes that do not match the rig, or no floor visible.
    """
    if markers is None and stereo_dir is None:
        raise ConfigError("frog ground-plane needs --markers FILE or --stereo-dir DIR")
    camera = GroundCamera.from_rig(rig)
    if camera.baseline_m <= 0:
        raise DataError("the rig has no baseline: re-create it with frog calibrate")
    provenance: dict = {"markers": None if markers is None else str(markers),
                        "stereo_dir": None if stereo_dir is None else str(stereo_dir)}
    lefts: list[np.ndarray] = []
    maps: list[np.ndarray] = []
    if stereo_dir is not None:
        lefts, maps, names = _rectified_frames(rig, stereo_dir, rectified, max_frames,
                                               disparity_config, progress)
        provenance["pairs"] = names
    left = lefts[0] if lefts else None
    if markers is not None:
        found = read_markers(markers)
        if found.floor is not None:
            plane = ground_from_markers(found.image, found.floor, camera)
        else:
            if not maps:
                raise ConfigError(f"markers in {markers} have no floor positions (x, y): "
                                  "give --stereo-dir to triangulate them, or add x and y")
            disp = _sample(maps[0], found.image, config.marker_window)
            bad = np.flatnonzero(~np.isfinite(disp))
            if bad.size:
                raise DataError(f"marker {int(bad[0])} in {markers} has no valid disparity "
                                f"around ({found.image[bad[0], 0]:.0f}, "
                                f"{found.image[bad[0], 1]:.0f}): move it onto textured floor")
            points = camera.backproject(found.image[:, 0], found.image[:, 1], disp)
            plane = ground_from_floor_points(points, camera)
        return GroundRun(plane, left, provenance)
    plane = ground_from_disparity(maps, camera, config.ransac, seed)
    return GroundRun(plane, left, provenance)


def find_ground_mono(camera: MonoCamera, markers: Path, image: Path | None = None
                     ) -> GroundRun:
    """The floor plane of a single camera from markers with floor positions.

    The markers' raw image pixels are undistorted into the camera's pinhole image, where the
    planar pose is fitted (:func:`frogcli.geometry.ground.ground_from_markers`); the plane
    carries the camera as its ``lens``.

    Parameters
    ----------
    camera : MonoCamera
    markers : Path
        ``markers.yaml`` with ``u, v`` in the raw (distorted) image and ``x, y`` (m) on the
        floor for every marker, at least 4.
    image : Path, optional
        A raw frame of the camera, undistorted for the preview.

    Raises
    ------
    ConfigError
        A marker without a floor position.
    DataError
        Bad files, too few markers, no pose, or an image of another size.
    """
    found = read_markers(markers)
    if found.floor is None:
        raise ConfigError(f"markers in {markers} need floor positions x and y (m) with "
                          "--camera: a single camera cannot triangulate them")
    plane = ground_from_markers(camera.undistort_points(found.image), found.floor,
                                camera.pinhole)
    undistorted = _undistorted_frame(camera, image)
    provenance = {"markers": str(markers), "image": None if image is None else str(image)}
    return GroundRun(replace(plane, lens=camera), undistorted, provenance)


def _undistorted_frame(camera: MonoCamera, image: Path | None) -> np.ndarray | None:
    if image is None:
        return None
    raw = read_image(image)
    if (raw.shape[1], raw.shape[0]) != tuple(camera.image_size):
        raise DataError(f"{image} is {raw.shape[1]}x{raw.shape[0]} but the camera was "
                        f"calibrated at {camera.width}x{camera.height}: use a frame of "
                        "this camera")
    return cv2.remap(raw, *camera.undistortion_maps(), cv2.INTER_LINEAR)


def find_ground_people(camera: MonoCamera, tracks: Path, height_m: float = 1.7,
                       image: Path | None = None, border_px: float = 2.0) -> GroundRun:
    """The floor plane of a single camera from boxes of people walking on it.

    Boxes that touch the image border (cut people) are left out; the feet (bottom centre)
    and heads (top centre) of the rest are undistorted into the camera's pinhole image and
    fitted (:func:`frogcli.geometry.ground_people.ground_from_people`).

    Parameters
    ----------
    camera : MonoCamera
    tracks : Path
        MOTChallenge boxes (``frame, id, x, y, w, h, ...``) of whole upright people in the
        raw image: an annotation, or the ``tracks.txt`` of ``frog run --images`` without a
        ground.
    height_m : float
        Mean height of the people (m).
    image : Path, optional
        A raw frame of the camera, undistorted for the preview.

    Raises
    ------
    DataError
        Bad files, too few whole boxes, or no plausible floor.
    """
    mot = read_mot(tracks, "tracks")
    x, y, w, h = mot.boxes.T
    inside = ((x > border_px) & (y > border_px) & (x + w < camera.width - border_px)
              & (y + h < camera.height - border_px))
    if not inside.any():
        raise DataError(f"{tracks}: no box lies inside the {camera.width}x{camera.height} "
                        "image: are these boxes of this camera?")
    centre = x + w / 2
    feet = camera.undistort_points(np.column_stack([centre, y + h])[inside])
    heads = camera.undistort_points(np.column_stack([centre, y])[inside])
    plane = ground_from_people(feet, heads, camera.pinhole, height_m)
    provenance = {"people": str(tracks), "image": None if image is None else str(image)}
    return GroundRun(replace(plane, lens=camera), _undistorted_frame(camera, image),
                     provenance)


def preview_path(output: Path) -> Path:
    """Where ``--preview`` writes for ``-o output``: ``NAME.preview.png`` beside it."""
    return Path(output).with_suffix(".preview.png")


def write_ground_run(run: GroundRun, output: Path, preview: bool, force: bool) -> list[Path]:
    """Write ``ground.yaml`` (and its preview); nothing is written if any output exists."""
    output = Path(output)
    targets = [output] + ([preview_path(output)] if preview else [])
    for path in targets:
        check_writable(path, force)
    if preview and run.left is None:
        raise ConfigError("--preview needs --image FILE (the grid is drawn on it, "
                          "undistorted)" if run.plane.lens is not None else
                          "--preview needs --stereo-dir (the grid is drawn on its first left "
                          "image)")
    if preview and run.left is not None:
        with atomic_path(targets[1], force) as tmp:
            write_image(tmp, draw_grid(run.left, run.plane))
    try:
        write_ground(output, run.plane, force, run.provenance)
    except BaseException:
        if preview and targets[1].exists():
            targets[1].unlink()
        raise
    return targets
