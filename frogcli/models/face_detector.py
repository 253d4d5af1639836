"""The learnt face detector: OpenCV's bundled Haar cascades, mapped to landmark boxes.

A Haar detection is not the box a landmark fitter is initialised with: it is larger, and its
centre sits higher than the centre of the 68 landmarks. :class:`FaceDetector` learns, per
cascade, the map from a detection ``(x, y, s, s)`` to the tight landmark box on training
images (centre offset and scale as fractions of the detection's side, a robust median over
the matched faces), and applies it to new detections. It is a model (learnt with the DRMF
model and stored in its artefact); chaining it with fitting is the face pipeline's
(:mod:`frogcli.pipelines.faces`). :func:`match_detection` tells which detection is a given
face (for the evaluation of detector-initialised fits).

The frontal cascade runs first; the profile cascade (on the image and its mirror, which
gives the other profile) only adds faces that overlap no frontal detection.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from frogcli.errors import ArtefactError, DataError, NotFittedError
from frogcli.geometry.boxes import box_intersections

#: Cascades that may be used, as file stems under ``cv2.data.haarcascades``.
KNOWN_CASCADES = ("frontalface_default", "frontalface_alt", "frontalface_alt2", "profileface")


def _load_cascade(name: str) -> cv2.CascadeClassifier:
    if name not in KNOWN_CASCADES:
        raise DataError(f"face cascade {name!r} is not one of {', '.join(KNOWN_CASCADES)}")
    path = f"{cv2.data.haarcascades}haarcascade_{name}.xml"
    cascade = cv2.CascadeClassifier(path)
    if cascade.empty():
        raise DataError(f"OpenCV's cascade {path} could not be loaded: reinstall "
                        "opencv-python-headless")
    return cascade


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection over union of boxes.

    Parameters
    ----------
    a : (N, 4) float
    b : (M, 4) float
        Boxes ``(x, y, w, h)`` in pixels.

    Returns
    -------
    iou : (N, M) float
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    inter = box_intersections(a, b)
    union = (a[:, 2] * a[:, 3])[:, None] + (b[:, 2] * b[:, 3])[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def _to_gray(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        image = cv2.cvtColor(image, code)
    if image.dtype != np.uint8:
        raise DataError(f"face detection needs a uint8 image, got {image.dtype}")
    return image


class FaceDetector:
    """OpenCV Haar face detection whose boxes are mapped to tight 68-landmark boxes.

    Parameters
    ----------
    cascades : sequence of str
        Cascade stems (see :data:`KNOWN_CASCADES`), tried in order; later ones only add
        faces that overlap no earlier detection. ``profileface`` also runs on the mirror.
    scale_factor, min_neighbors, min_size
        ``cv2.CascadeClassifier.detectMultiScale`` settings (``min_size`` in pixels).
    max_side : int
        Images with a larger side are shrunk to it for detection (boxes are scaled back).
    later_if_none : bool
        Run a later cascade only when the earlier ones found no face: about 4 times faster
        with the profile cascade (which runs twice, on the image and its mirror), but on
        the sample photos it finds 15 of 20 faces instead of 16 (a profile beside frontal
        faces is lost).
    max_fit_images : int
        At most this many training images (a seeded sample) are used by :meth:`fit`.
    seed : int
        Seed of that sample.

    Attributes
    ----------
    maps_ : (C, 4) float64
        Per cascade: centre offset ``(dx, dy)`` and ``(log w, log h)`` of the landmark box,
        as fractions of (and log ratios to) the detection's side.
    spread_ : (C, 4) float64
        Per cascade: the median absolute deviation of the same quantities (how well the map
        fits).
    n_matched_ : (C,) int
        Training faces each cascade's map was learned from.
    """

    def __init__(self, cascades: Sequence[str] = ("frontalface_default", "profileface"),
                 scale_factor: float = 1.15, min_neighbors: int = 4, min_size: int = 24,
                 max_side: int = 1024, later_if_none: bool = False, max_fit_images: int = 400,
                 seed: int = 0) -> None:
        self.cascades = tuple(cascades)
        self.scale_factor = scale_factor
        self.min_neighbors = min_neighbors
        self.min_size = min_size
        self.max_side = max_side
        self.later_if_none = later_if_none
        self.max_fit_images = max_fit_images
        self.seed = seed
        self._classifiers: dict[str, cv2.CascadeClassifier] = {}

    def _classifier(self, name: str) -> cv2.CascadeClassifier:
        if name not in self._classifiers:
            self._classifiers[name] = _load_cascade(name)
        return self._classifiers[name]

    def raw_detections(self, image: np.ndarray, near: Sequence[float] | None = None,
                       first_found: bool = False) -> list[np.ndarray]:
        """Detections of each cascade before the map.

        Parameters
        ----------
        image : (H, W) or (H, W, 3) uint8
        near : (x, y, w, h), optional
            Only look for faces of a size comparable to this box (half to 2.5 times its
            larger side) around it: what :meth:`fit` needs, several times faster than a
            whole-image search.
        first_found : bool
            Skip the later cascades once one has found a face (their lists stay empty).

        Returns
        -------
        list of (K_c, 4) float64
            Per cascade, boxes ``(x, y, w, h)`` in pixels of ``image``; for ``profileface``
            the mirrored detections are flipped back and their ``w`` is negative (so that
            the map, learned for one profile, is mirrored for them).
        """
        gray = _to_gray(image)
        scale = 1.0
        if max(gray.shape) > self.max_side:
            scale = self.max_side / max(gray.shape)
            gray = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        # Equalised over the whole image (as in detect) before any crop.
        gray = cv2.equalizeHist(gray)
        x0 = y0 = 0
        sizes = (self.min_size, 0)
        if near is not None:
            bx, by, bw, bh = (float(v) * scale for v in near)
            side = max(bw, bh)
            x0, y0 = max(0, int(bx - 1.5 * side)), max(0, int(by - 1.5 * side))
            x1 = min(gray.shape[1], int(np.ceil(bx + bw + 1.5 * side)))
            y1 = min(gray.shape[0], int(np.ceil(by + bh + 1.5 * side)))
            gray = gray[y0:y1, x0:x1]
            sizes = (max(self.min_size, int(0.5 * side)), int(np.ceil(2.5 * side)) + 1)
        width = gray.shape[1]
        out = []
        for name in self.cascades:
            if first_found and any(len(o) for o in out):
                out.append(np.zeros((0, 4)))
                continue
            found = self._detect(self._classifier(name), gray, sizes)
            if name == "profileface":
                mirrored = self._detect(self._classifier(name), np.ascontiguousarray(
                    gray[:, ::-1]), sizes)
                # Flip back: x' = W - x - w; a negative width marks the mirrored profile.
                mirrored[:, 0] = width - mirrored[:, 0]
                mirrored[:, 2] = -mirrored[:, 2]
                found = np.vstack([found, mirrored])
            found[:, 0] += x0
            found[:, 1] += y0
            out.append(found / scale)
        return out

    def _detect(self, classifier: cv2.CascadeClassifier, gray: np.ndarray,
                sizes: tuple[int, int]) -> np.ndarray:
        lo, hi = sizes
        if min(gray.shape) < lo or (hi and hi < lo):
            return np.zeros((0, 4))
        boxes = classifier.detectMultiScale(gray, scaleFactor=self.scale_factor,
                                            minNeighbors=self.min_neighbors,
                                            minSize=(lo, lo), maxSize=(hi, hi))
        return np.asarray(boxes, dtype=np.float64).reshape(-1, 4)

    @staticmethod
    def _unsigned(boxes: np.ndarray) -> np.ndarray:
        """Boxes with mirrored (negative-width) ones turned into ordinary boxes."""
        boxes = np.array(boxes, dtype=np.float64).reshape(-1, 4)
        neg = boxes[:, 2] < 0
        boxes[neg, 0] += boxes[neg, 2]
        boxes[neg, 2] = -boxes[neg, 2]
        return boxes

    @staticmethod
    def _targets(det: np.ndarray, box: np.ndarray) -> np.ndarray:
        """``(dx, dy, log w, log h)`` of landmark ``box`` relative to detection ``det``."""
        side = abs(det[2])
        mirror = -1.0 if det[2] < 0 else 1.0
        left = det[0] - side if det[2] < 0 else det[0]
        dcx, dcy = left + side / 2, det[1] + det[3] / 2
        cx, cy = box[0] + box[2] / 2, box[1] + box[3] / 2
        return np.array([mirror * (cx - dcx) / side, (cy - dcy) / side,
                         np.log(box[2] / side), np.log(box[3] / side)])

    def fit(self, images: list[np.ndarray], boxes: list[tuple]) -> FaceDetector:
        """Learn each cascade's map from detections to the landmark boxes of training faces.

        Parameters
        ----------
        images : list of (H, W) or (H, W, 3) uint8
        boxes : list of (x, y, w, h)
            The tight landmark box of one face in each image, pixels.

        Returns
        -------
        self

        Raises
        ------
        DataError
            No images, lengths differ, or the first cascade matched no training face.
        """
        if len(images) != len(boxes):
            raise DataError(f"face detector: {len(images)} images but {len(boxes)} boxes")
        if not images:
            raise DataError("face detector: no training images")
        order = np.arange(len(images))
        if len(order) > self.max_fit_images:
            rng = np.random.default_rng(self.seed)
            order = np.sort(rng.choice(order, self.max_fit_images, replace=False))
        targets: list[list[np.ndarray]] = [[] for _ in self.cascades]
        for i in order:
            gt = np.asarray(boxes[i], dtype=np.float64)
            for c, dets in enumerate(self.raw_detections(images[i], near=gt)):
                j = self._match(dets, gt)
                if j is not None:
                    targets[c].append(self._targets(dets[j], gt))
        if not targets[0]:
            raise DataError(f"face detector: the {self.cascades[0]} cascade found none of "
                            f"the {len(order)} training faces: check the training images")
        maps = np.zeros((len(self.cascades), 4))
        spread = np.zeros((len(self.cascades), 4))
        for c, rows in enumerate(targets):
            # A cascade that matched too few faces borrows the first cascade's map.
            values = np.asarray(rows if len(rows) >= 5 else targets[0])
            maps[c] = np.median(values, axis=0)
            spread[c] = np.median(np.abs(values - maps[c]), axis=0)
        self.maps_ = maps
        self.spread_ = spread
        self.n_matched_ = np.array([len(t) for t in targets], dtype=np.int64)
        self.n_fit_images_ = len(order)
        return self

    def _match(self, dets: np.ndarray, gt: np.ndarray) -> int | None:
        """The detection of the face ``gt``: its centre inside the box, size comparable."""
        if len(dets) == 0:
            return None
        plain = self._unsigned(dets)
        centre = plain[:, :2] + plain[:, 2:] / 2
        gcx, gcy = gt[0] + gt[2] / 2, gt[1] + gt[3] / 2
        ratio = plain[:, 2] / max(gt[2], gt[3], 1e-9)
        dist = np.hypot(centre[:, 0] - gcx, centre[:, 1] - gcy) / max(gt[2], gt[3], 1e-9)
        ok = (np.abs(centre[:, 0] - gcx) < gt[2] / 2) & (np.abs(centre[:, 1] - gcy) < gt[3] / 2)
        ok &= (ratio > 0.5) & (ratio < 2.5)
        if not ok.any():
            return None
        return int(np.flatnonzero(ok)[np.argmin(dist[ok])])

    def _check_fitted(self) -> None:
        if not hasattr(self, "maps_"):
            raise NotFittedError("the face detector is not fitted: train a model with the "
                                 "detector enabled, or pass --boxes / --init gt-box")

    def detect(self, image: np.ndarray) -> np.ndarray:
        """Estimated tight landmark boxes of the faces in an image.

        Parameters
        ----------
        image : (H, W) or (H, W, 3) uint8

        Returns
        -------
        boxes : (K, 4) float64
            ``(x, y, w, h)`` in pixels, left to right; ``K = 0`` when no face is found.

        Raises
        ------
        NotFittedError
            The maps were never learned.
        """
        self._check_fitted()
        kept: list[np.ndarray] = []
        kept_raw = np.zeros((0, 4))
        for c, dets in enumerate(self.raw_detections(image, first_found=self.later_if_none)):
            if len(dets) == 0:
                continue
            plain = self._unsigned(dets)
            if c > 0 and len(kept_raw):
                fresh = box_iou(plain, kept_raw).max(axis=1) < 0.3
                dets, plain = dets[fresh], plain[fresh]
            # Overlapping detections of one cascade (a profile seen in both mirrors) merge.
            for j in _suppress(plain):
                kept.append(self._apply(c, dets[j]))
                kept_raw = np.vstack([kept_raw, plain[j]])
        if not kept:
            return np.zeros((0, 4))
        boxes = np.asarray(kept)
        return boxes[np.argsort(boxes[:, 0], kind="stable")]

    def _apply(self, c: int, det: np.ndarray) -> np.ndarray:
        dx, dy, lw, lh = self.maps_[c]
        side = abs(det[2])
        left = det[0] - side if det[2] < 0 else det[0]
        mirror = -1.0 if det[2] < 0 else 1.0
        cx = left + side / 2 + mirror * dx * side
        cy = det[1] + det[3] / 2 + dy * side
        w, h = np.exp(lw) * side, np.exp(lh) * side
        return np.array([cx - w / 2, cy - h / 2, w, h])

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The fitted detector as arrays (for an artefact group).

        Raises
        ------
        NotFittedError
        """
        self._check_fitted()
        return {
            "cascades": np.array(self.cascades, dtype=str),
            "maps": self.maps_.copy(),
            "spread": self.spread_.copy(),
            "n_matched": self.n_matched_.copy(),
            "settings": np.array([self.scale_factor, self.min_neighbors, self.min_size,
                                  self.max_side, self.max_fit_images, self.seed,
                                  float(self.later_if_none)], dtype=np.float64),
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> FaceDetector:
        """Restore a detector written by :meth:`to_arrays`.

        Raises
        ------
        ArtefactError
            Missing or inconsistent arrays.
        """
        try:
            cascades = [str(c) for c in np.asarray(arrays["cascades"]).reshape(-1)]
            maps = np.asarray(arrays["maps"], dtype=np.float64)
            spread = np.asarray(arrays["spread"], dtype=np.float64)
            n_matched = np.asarray(arrays["n_matched"], dtype=np.int64)
            s = np.asarray(arrays["settings"], dtype=np.float64)
        except KeyError as exc:
            raise ArtefactError(f"the face detector in the model lacks {exc}: re-train the "
                                "model") from None
        if maps.shape != (len(cascades), 4) or len(s) != 7:
            raise ArtefactError(f"the face detector in the model has maps of shape "
                                f"{maps.shape} for {len(cascades)} cascades: re-train it")
        unknown = [c for c in cascades if c not in KNOWN_CASCADES]
        if unknown:
            raise ArtefactError(f"the face detector in the model uses unknown cascades "
                                f"{unknown}: re-train it with this frog")
        det = cls(cascades, scale_factor=float(s[0]), min_neighbors=int(s[1]),
                  min_size=int(s[2]), max_side=int(s[3]), max_fit_images=int(s[4]),
                  seed=int(s[5]), later_if_none=bool(s[6]))
        det.maps_, det.spread_, det.n_matched_ = maps, spread, n_matched
        return det


def _suppress(boxes: np.ndarray, iou: float = 0.3) -> list[int]:
    """Greedy non-maximum suppression by box size (larger first); indices kept."""
    order = np.argsort(-boxes[:, 2] * boxes[:, 3], kind="stable")
    keep: list[int] = []
    for i in order:
        if not keep or box_iou(boxes[i:i + 1], boxes[keep]).max() < iou:
            keep.append(int(i))
    return keep


def match_detection(boxes: np.ndarray, gt_box: Sequence[float],
                    min_iou: float = 0.3) -> int | None:
    """The detected landmark box that is a given face, or ``None`` (a detector miss).

    Parameters
    ----------
    boxes : (K, 4) float
        Detected (mapped) landmark boxes.
    gt_box : (x, y, w, h)
        The face's true landmark box.
    min_iou : float
        Less overlap than this is no detection of that face.
    """
    if len(boxes) == 0:
        return None
    overlap = box_iou(np.asarray(gt_box, dtype=np.float64)[None], boxes)[0]
    best = int(np.argmax(overlap))
    return best if overlap[best] >= min_iou else None
