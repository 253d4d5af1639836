"""The people of a generated sequence, without images: the crops they come from, their soft
masks, and the crowd that enters, walks and leaves the rig's view.

A person walks so that its orientation relative to the viewing ray stays its crop's angle,
so its path bends as the ray turns; people enter where their path comes into view and are
dropped once out of it; each crop serves at most one track.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from frogcli.geometry.ground import GroundCamera
from frogcli.io.images import read_image
from frogcli.io.peds import LABELS_FILE, list_images, read_orientation_labels
from frogcli.synth.sequence.config import (
    StereoSequenceConfig,
    _project,
    floor_to_camera,
    rig_pose,
)

_SUBSTEPS = 4                      # motion integration steps per frame


def _silhouette(width: int, height: int) -> np.ndarray:
    """(H, W) uint8 0/1: a walking person filling the crop's height (head, shoulders and
    arms, hips, legs apart), kept off the crop's corners."""
    mask = np.zeros((height, width), np.uint8)
    w, h = float(width), float(height)

    def pt(fx: float, fy: float) -> tuple[int, int]:
        return round(fx * (w - 1)), round(fy * (h - 1))

    cv2.ellipse(mask, pt(0.5, 0.075), (max(1, int(0.15 * w)), max(1, int(0.07 * h))), 0, 0,
                360, 1, -1)
    cv2.ellipse(mask, pt(0.5, 0.33), (max(1, int(0.38 * w)), max(1, int(0.19 * h))), 0, 0,
                360, 1, -1)
    body = np.array([pt(0.36, 0.12), pt(0.64, 0.12), pt(0.84, 0.22), pt(0.82, 0.52),
                     pt(0.82, 0.97), pt(0.68, 1.0), pt(0.53, 0.62), pt(0.47, 0.62),
                     pt(0.32, 1.0), pt(0.18, 0.97), pt(0.18, 0.52), pt(0.16, 0.22)], np.int32)
    cv2.fillPoly(mask, [body], 1)
    return mask


def person_mask(crop: np.ndarray) -> np.ndarray:
    """A soft person mask of a tight person crop (the person filling its height).

    A person-shaped silhouette is the prior: GrabCut (seeded, so repeatable) refines it to
    the crop's person inside a band around the silhouette (never beyond it, so the crop's
    corners stay out). Rows where GrabCut keeps less than half of the silhouette's width
    (legs the colour of the pavement are often taken for background) keep the silhouette's
    row. The result is feathered.

    Parameters
    ----------
    crop : (H, W, 3) uint8 BGR

    Returns
    -------
    (H, W) float32 in [0, 1]
    """
    h, w = crop.shape[:2]
    prior = _silhouette(w, h)
    mask = prior
    band = max(1, round(w / 12))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * band + 1, 2 * band + 1))
    outer = cv2.dilate(prior, kernel)
    core = cv2.erode(prior, kernel, iterations=2)
    if core.any() and (outer == 0).any():
        labels = np.where(prior > 0, cv2.GC_PR_FGD, cv2.GC_PR_BGD).astype(np.uint8)
        labels[outer == 0] = cv2.GC_BGD
        labels[core > 0] = cv2.GC_FGD
        cv2.setRNGSeed(0)
        cv2.grabCut(crop, labels, None, np.zeros((1, 65)), np.zeros((1, 65)), 4,
                    cv2.GC_INIT_WITH_MASK)
        refined = ((labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)).astype(np.uint8)
        refined = cv2.morphologyEx(refined, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
        lost = refined.sum(axis=1) < 0.5 * prior.sum(axis=1)
        mask = np.where(lost[:, None], prior, refined)
    soft = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), max(0.7, 0.012 * h))
    return np.clip(soft * (outer > 0), 0.0, 1.0)


@dataclass(frozen=True)
class Crop:
    """A person crop of the people folder and its orientation (degrees, ``None`` unknown)."""

    path: Path
    orientation_deg: float | None


def read_crops(folder: Path) -> list[Crop]:
    """The crops of a people folder: those ``labels.csv`` lists (with their angles) when it
    exists, else every image (angles unknown).

    Raises
    ------
    DataError
        Missing folder, no image, bad ``labels.csv``.
    """
    folder = Path(folder)
    files = list_images(folder)
    if not (folder / LABELS_FILE).is_file():
        return [Crop(p, None) for p in files]
    return [Crop(folder / row["file"], float(row["orientation_deg"]) % 360.0)
            for row in read_orientation_labels(folder)]


@dataclass
class Walker:
    """One person of the crowd (mutable: the position moves).

    Attributes
    ----------
    id : int
        Track id (1-based, in order of appearance).
    crop, mask : (h, w, 3) float32 and (h, w) float32
        The crop as drawn (mirrored when ``mirrored``) and its soft mask.
    source : str
        File name of the crop.
    orientation_deg : float or None
        Relative to the viewing ray (as the experts), ``None`` when the folder had no labels.
    walk_rad : float
        The angle it walks by (the orientation, or a random one when unknown).
    height_m, speed_mps : float
    position : (2,) float64
        Floor ``(x, y)`` of the feet (m).
    seen : bool
        Has been in view (a walker that was in view and left is no longer counted).
    """

    id: int
    crop: np.ndarray
    mask: np.ndarray
    source: str
    mirrored: bool
    orientation_deg: float | None
    walk_rad: float
    height_m: float
    speed_mps: float
    position: np.ndarray
    seen: bool = False

    @property
    def width_m(self) -> float:
        """Billboard width (m): the crop's aspect at the person's height."""
        return self.height_m * self.crop.shape[1] / self.crop.shape[0]


def walk_direction(position: np.ndarray, walk_rad: float) -> np.ndarray:
    """Unit floor direction of a person at floor ``(x, y)`` keeping the angle ``walk_rad``
    to the viewing ray (0: towards the rig, pi/2: to the right, pi: away)."""
    rel = walk_rad - np.arctan2(position[0], position[1])
    return np.array([np.sin(rel), -np.cos(rel)])


class Crowd:
    """People entering, walking and leaving a rig's view (the simulation, no images).

    Parameters
    ----------
    crops : list of Crop
        Drawn in a random order, each at most once.
    config : StereoSequenceConfig
    camera : GroundCamera
    rng : numpy.random.Generator
    """

    def __init__(self, crops: list[Crop], config: StereoSequenceConfig, camera: GroundCamera,
                 rng: np.random.Generator) -> None:
        self.config = config
        self.camera = camera
        self.pose = rig_pose(config.rig)
        self.rng = rng
        self.pending = [crops[i] for i in rng.permutation(len(crops))]
        self.walkers: list[Walker] = []
        self.used: list[Walker] = []
        self.target = 0
        self.frame = 0

    def _new_walker(self, position: np.ndarray) -> Walker | None:
        if not self.pending:
            return None
        crop = self.pending.pop(0)
        image = read_image(crop.path)
        mask = person_mask(image)
        p = self.config.people
        mirrored = bool(self.rng.random() < p.mirror_share)
        angle = crop.orientation_deg
        if mirrored:
            image, mask = image[:, ::-1], mask[:, ::-1]
            angle = None if angle is None else (360.0 - angle) % 360.0
        walk = np.radians(angle) if angle is not None else float(self.rng.uniform(0, 2 * np.pi))
        walker = Walker(len(self.used) + 1, np.ascontiguousarray(image, np.float32),
                        np.ascontiguousarray(mask), crop.path.name, mirrored, angle,
                        float(walk), float(self.rng.uniform(*p.height_m)),
                        float(self.rng.uniform(*p.speed_mps)), position)
        self.used.append(walker)
        return walker

    def _random_inside(self) -> np.ndarray:
        """A floor point in view: depth in range, feet inside the image."""
        lo, hi = self.config.people.depth_m
        for _ in range(100):
            y = float(self.rng.uniform(lo, hi))
            x = float(self.rng.uniform(-1.0, 1.0) * y * self.camera.width / 2
                      / self.camera.focal_px)
            if self.in_view(np.array([x, y])):
                break
        return np.array([x, y])

    def foot_camera(self, position: np.ndarray) -> np.ndarray:
        """Camera-frame feet (m) of a floor position."""
        return floor_to_camera(np.array([position[0], position[1], 0.0]), self.pose)

    def in_view(self, position: np.ndarray) -> bool:
        """Counted as in view: depth within ``people.depth_m`` and the feet in the image."""
        foot = self.foot_camera(position)
        lo, hi = self.config.people.depth_m
        if not lo <= foot[2] <= hi:
            return False
        u, _ = _project(foot, self.camera)
        return 0 <= u < self.camera.width

    def _alive(self, position: np.ndarray, width_m: float) -> bool:
        """Still in the scene: not past the rig, not beyond the far entry line, and the
        person's box not entirely beside the image."""
        foot = self.foot_camera(position)
        if np.hypot(*position) < self.config.people.near_m:
            return False
        if foot[2] > self.config.people.depth_m[1] + 1.0 or foot[2] <= 0.1:
            return False
        u, _ = _project(foot, self.camera)
        half = self.camera.focal_px * width_m / 2 / foot[2]
        return -half < u < self.camera.width + half

    def _entry(self, walker: Walker) -> np.ndarray:
        """Where the walker's path comes into the scene: walk back from a point in view
        until just before it leaves (60 s at most)."""
        pos = self._random_inside()
        step = 0.1 * walker.speed_mps
        for _ in range(600):
            back = pos - step * walk_direction(pos, walker.walk_rad)
            if not self._alive(back, walker.width_m):
                break
            pos = back
        return pos

    def step(self) -> list[Walker]:
        """Advance one frame (the first call places the first people in view) and return
        the people in the scene."""
        p = self.config.people
        fps = self.config.fps
        if self.frame == 0 or self.frame % max(1, round(p.retarget_s * fps)) == 0:
            self.target = int(self.rng.integers(p.count[0], p.count[1] + 1))
        if self.frame == 0:
            for _ in range(self.target):
                walker = self._new_walker(self._random_inside())
                if walker is not None:
                    self.walkers.append(walker)
        else:
            dt = 1.0 / fps / _SUBSTEPS
            for walker in self.walkers:
                for _ in range(_SUBSTEPS):
                    walker.position = walker.position + dt * walker.speed_mps * walk_direction(
                        walker.position, walker.walk_rad)
            self.walkers = [w for w in self.walkers if self._alive(w.position, w.width_m)]
            entering = sum(1 for w in self.walkers if not w.seen)
            shown = sum(1 for w in self.walkers if self.in_view(w.position))
            # entering takes a second or two: below the minimum, two may enter at once
            if shown + entering < self.target or (shown < p.count[0] and entering < 2):
                walker = self._new_walker(np.zeros(2))
                if walker is not None:
                    walker.position = self._entry(walker)
                    self.walkers.append(walker)
        for walker in self.walkers:
            walker.seen |= self.in_view(walker.position)
        self.frame += 1
        return list(self.walkers)
