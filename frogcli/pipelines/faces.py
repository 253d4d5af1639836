"""The face pipeline of ``frog fit``: images -> face boxes -> fitted landmarks -> files.

Boxes come from the model's face detector (:class:`~frogcli.models.face_detector.FaceDetector`,
learnt with the model and stored in it), from a ``--boxes`` JSON/CSV file, or from the
landmarks already beside an image (``--init gt-box``: the tight box of ``NAME.pts`` /
``NAME_1.pts`` … / ``NAME.ljson``).
Every box is the tight box of the 68 landmarks, which is what the DRMF model is fitted from.

Outputs in one folder, written atomically (all or nothing): ``NAME.pts`` for an image
``NAME.*`` with one face, ``NAME_1.pts``, ``NAME_2.pts`` … for several (left to right), and
``NAME.json`` per image (points, pitch/yaw/roll in degrees, score, view); ``annotated/NAME.jpg``
with ``annotate``.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, is_dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from frogcli.errors import ConfigError, DataError
from frogcli.io.atomic import atomic_dir, check_dir_writable
from frogcli.io.images import images_in, is_image_path, read_image, write_image
from frogcli.io.landmarks import landmark_box, read_landmarks, select_points, write_pts

INITS = ("detector", "gt-box")
#: Fitting score below which a detection is not a face. With the shipped model, on 286
#: detected faces of the training split 1 scored below it (18.8), and 6 of the 8 Haar
#: detections on the 35 person-free images of ../shared/data/peds/negatives did.
DEFAULT_MIN_SCORE = 22.0
FIT_FITTERS = ("drmf", "rlms", "mean-shape")


@dataclass(frozen=True)
class FittedFace:
    """One fitted face of an image.

    Attributes
    ----------
    name : str
        ``NAME`` (one face) or ``NAME_k`` (k-th of several, 1-based, left to right).
    box : (4,) float
        The ``(x, y, w, h)`` landmark box the fit started from, pixels.
    result : FitResult
        The model's result (``points`` (68, 2), ``pose_deg``, ``score``, ``view``, ``n_iter``).
    """

    name: str
    box: tuple[float, float, float, float]
    result: Any


@dataclass
class ImageFaces:
    """The faces fitted in one image.

    Attributes
    ----------
    image_path : Path
    size : (width, height)
    faces : list of FittedFace
    note : str
        Why no face was fitted, or how many detections were rejected (else empty).
    rejected : int
        Detections rejected for a low fitting score.
    """

    image_path: Path
    size: tuple[int, int]
    faces: list[FittedFace] = field(default_factory=list)
    note: str = ""
    rejected: int = 0


@dataclass
class FitRun:
    """What ``frog fit`` did.

    Attributes
    ----------
    images : list of ImageFaces
    output : Path
    files : list of Path
        Every file written.
    """

    images: list[ImageFaces]
    output: Path
    files: list[Path] = field(default_factory=list)

    @property
    def n_faces(self) -> int:
        return sum(len(im.faces) for im in self.images)

    @property
    def without_face(self) -> list[ImageFaces]:
        return [im for im in self.images if not im.faces]

    def summary(self) -> dict[str, Any]:
        """JSON-ready counts and per-image face counts."""
        return {"output": str(self.output), "n_images": len(self.images),
                "n_faces": self.n_faces, "n_images_without_face": len(self.without_face),
                "n_detections_rejected": sum(im.rejected for im in self.images),
                "images": [{"image": str(im.image_path), "faces": len(im.faces),
                            **({"note": im.note} if im.note else {})} for im in self.images]}


def collect_images(inputs: Sequence[Path]) -> list[Path]:
    """Image files given directly or found (not recursively) in folders, in order.

    Raises
    ------
    DataError
        A path that does not exist or is not an image, a folder without images, or two
        images with the same stem (their outputs would collide).
    """
    images: list[Path] = []
    for entry in map(Path, inputs):
        if entry.is_dir():
            found = images_in(entry)
            if not found:
                raise DataError(f"folder {entry} has no images: pass image files or folders "
                                "of images")
            images.extend(found)
        elif entry.is_file():
            if not is_image_path(entry):
                raise DataError(f"{entry} is not an image (by its suffix): pass image files "
                                "or folders of images")
            images.append(entry)
        else:
            raise DataError(f"{entry} does not exist: check the path")
    if not images:
        raise DataError("no images given: pass image files or folders")
    by_stem: dict[str, Path] = {}
    for path in images:
        if path.stem in by_stem and by_stem[path.stem] != path:
            raise DataError(f"{by_stem[path.stem]} and {path} have the same name "
                            f"{path.stem!r}: their outputs would collide; fit them into "
                            "different -o folders")
        by_stem[path.stem] = path
    return list(by_stem.values())


def read_boxes(path: Path) -> dict[str, list[tuple[float, float, float, float]]]:
    """Face boxes per image from a JSON or CSV file.

    The boxes are tight landmark boxes ``(x, y, w, h)`` in pixels. JSON: an object mapping an
    image (file name, stem or path) to a list of boxes, or a list of ``{"image": …, "box":
    [x, y, w, h]}``. CSV: a header ``image,x,y,w,h`` and one row per face.

    Returns
    -------
    dict
        Image key (as written in the file) to its boxes.

    Raises
    ------
    DataError
        Missing file, other suffix, unparseable content (file and line or entry named).
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"boxes file {path} does not exist: check --boxes")
    table: dict[str, list[tuple[float, float, float, float]]] = {}
    suffix = path.suffix.lower()
    if suffix == ".json":
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise DataError(f"boxes file {path} is not valid JSON ({exc}): fix it") from None
        if isinstance(doc, dict):
            entries = list(doc.items())
        elif isinstance(doc, list):
            entries = [(e.get("image"), [e.get("box")]) if isinstance(e, dict) else (None, None)
                       for e in doc]
        else:
            raise DataError(f"boxes file {path}: expected an object or a list: see frog fit "
                            "--help")
        for key, boxes in entries:
            if not isinstance(key, str) or not isinstance(boxes, list):
                raise DataError(f"boxes file {path}: entry {key!r} is not image -> "
                                "[[x, y, w, h], ...]: fix it")
            for box in boxes:
                table.setdefault(key, []).append(_box(box, f"{path} entry {key!r}"))
        return table
    if suffix == ".csv":
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            missing = {"image", "x", "y", "w", "h"} - set(reader.fieldnames or [])
            if missing:
                raise DataError(f"boxes file {path}: the header lacks {sorted(missing)}: "
                                "expected image,x,y,w,h")
            for row in reader:
                where = f"{path} line {reader.line_num}"
                table.setdefault(row["image"], []).append(
                    _box([row["x"], row["y"], row["w"], row["h"]], where))
        return table
    raise DataError(f"boxes file {path}: use a .json or .csv file")


def _box(value: Any, where: str) -> tuple[float, float, float, float]:
    try:
        x, y, w, h = (float(v) for v in value)
    except (TypeError, ValueError):
        raise DataError(f"{where}: a box must be 4 numbers x, y, w, h, got {value!r}") from None
    if not (np.isfinite([x, y, w, h]).all() and w > 1 and h > 1):
        raise DataError(f"{where}: box {[x, y, w, h]} needs finite values and w, h > 1")
    return x, y, w, h


def _boxes_of(table: dict[str, list], image_path: Path) -> list | None:
    for key in (str(image_path), image_path.name, image_path.stem):
        if key in table:
            return table[key]
    resolved = image_path.resolve()
    for key, boxes in table.items():
        if Path(key).resolve() == resolved:
            return boxes
    return None


def gt_boxes(image_path: Path) -> list[tuple[float, float, float, float]]:
    """Tight boxes of the landmarks beside an image: ``NAME.pts`` / ``.ljson``, else
    ``NAME_1.pts``, ``NAME_2.pts`` … (the layout ``frog fit`` writes)."""
    for suffix in (".pts", ".ljson"):
        single = image_path.with_suffix(suffix)
        if single.is_file():
            return [landmark_box(read_landmarks(single))]
    boxes = []
    k = 1
    while (numbered := image_path.with_name(f"{image_path.stem}_{k}.pts")).is_file():
        boxes.append(landmark_box(read_landmarks(numbered)))
        k += 1
    return boxes


def check_fit_options(output: Path, init: str, fitter: str, n_points: int,
                      force: bool) -> None:
    """Fail early (before a model is loaded) on bad options or an existing output.

    Raises
    ------
    ConfigError
        Unknown init, fitter or point count.
    OutputExistsError
        ``output`` is a non-empty folder (or a file) and ``force`` is false.
    """
    if init not in INITS:
        raise ConfigError(f"--init {init!r}: choose {' or '.join(INITS)}")
    if fitter not in FIT_FITTERS:
        raise ConfigError(f"--fitter {fitter!r}: choose one of {', '.join(FIT_FITTERS)}")
    if n_points not in (68, 66):
        raise ConfigError(f"--points {n_points}: frog fit writes 68 or 66 points")
    check_dir_writable(output, force)


def fit_detected(model: Any, image: np.ndarray, box: Sequence[float], fitter: str = "drmf",
                 refits: int = 1) -> Any:
    """Fit a face from a detector box, then again from the tight box of the fitted points.

    A detector's box (mapped to a landmark box) is off by a tenth of the face or so, more
    than the model was trained to recover from; the box of a first fit's points is much
    closer to the true landmark box. On the validation faces one re-fit cut the failures
    (NME > 0.08) from detector boxes by about a third; from true landmark boxes it does not
    help, so it is only used for detections.

    Parameters
    ----------
    model : DRMF
    image : (H, W) or (H, W, 3) uint8
    box : (x, y, w, h)
        The detector's landmark box, pixels.
    fitter : str
    refits : int
        Re-fits after the first fit (0: fit once).

    Returns
    -------
    FitResult
        Of the last fit (``n_iter`` counts the iterations of all fits).
    """
    result = model.fit(image, tuple(box), fitter=fitter)
    total = result.n_iter
    for _ in range(refits):
        result = model.fit(image, landmark_box(result.points), fitter=fitter)
        total += result.n_iter
    return replace(result, n_iter=total) if is_dataclass(result) else result


def fit_images(model: Any, inputs: Sequence[Path], output: Path, *,
               boxes_file: Path | None = None, init: str = "detector", fitter: str = "drmf",
               n_points: int = 68, annotate: bool = False, force: bool = False,
               refits: int = 1, min_score: float = DEFAULT_MIN_SCORE,
               progress: Callable[[int, int], None] | None = None) -> FitRun:
    """Fit the faces of images and write ``.pts``, JSON and (optionally) annotated images.

    Parameters
    ----------
    model : DRMF
        A loaded model (``fit(image, box, fitter)`` and ``detector``).
    inputs : sequence of Path
        Image files and folders of images.
    output : Path
        Output folder (replaced only with ``force``).
    boxes_file : Path, optional
        JSON/CSV boxes (see :func:`read_boxes`); overrides ``init``.
    init : {"detector", "gt-box"}
    fitter : {"drmf", "rlms", "mean-shape"}
    n_points : {68, 66}
        Points written to ``.pts`` and JSON.
    annotate : bool
        Also write ``annotated/NAME.jpg`` with the points, the box and a pose axis.
    force : bool
    refits : int
        Re-fits of a detected face from the box of its fitted points (see
        :func:`fit_detected`); boxes from ``--boxes`` or ``gt-box`` are fitted once.
    min_score : float
        A detection whose fit scores less (sum over the 68 landmarks of the patch experts'
        probability) is rejected as no face; given boxes are always kept.
    progress : callable(done, total), optional

    Returns
    -------
    FitRun

    Raises
    ------
    ConfigError
        Unknown init, fitter or point count; detector init with a model without detector.
    DataError
        Bad inputs or boxes file.
    OutputExistsError
        ``output`` exists, is not empty and ``force`` is false.
    """
    check_fit_options(output, init, fitter, n_points, force)
    images = collect_images(inputs)
    table = read_boxes(boxes_file) if boxes_file is not None else None
    if table is None and init == "detector" and getattr(model, "detector", None) is None:
        raise ConfigError("the model has no face detector: pass --boxes FILE or --init "
                          "gt-box, or train the model with detector.enabled: true")
    report = progress or (lambda done, total: None)
    run_images: list[ImageFaces] = []
    with atomic_dir(Path(output), force) as tmp:
        files: list[str] = []
        for i, image_path in enumerate(images):
            image = read_image(image_path)
            faces = ImageFaces(image_path, (image.shape[1], image.shape[0]))
            if table is not None:
                boxes = _boxes_of(table, image_path)
                if boxes is None:
                    faces.note = f"not in {boxes_file}"
                    boxes = []
            elif init == "gt-box":
                boxes = gt_boxes(image_path)
                if not boxes:
                    faces.note = "no .pts or .ljson beside it for --init gt-box"
            else:
                boxes = [tuple(float(v) for v in b) for b in model.detector.detect(image)]
                if not boxes:
                    faces.note = "no face found by the detector"
            boxes = sorted(boxes, key=lambda b: b[0])
            detected = table is None and init == "detector"
            fits = [(box, fit_detected(model, image, box, fitter, refits) if detected else
                     model.fit(image, tuple(box), fitter=fitter)) for box in boxes]
            if detected:
                kept = [(box, r) for box, r in fits if r.score >= min_score]
                if len(kept) < len(fits):
                    faces.rejected = len(fits) - len(kept)
                    faces.note = (f"{faces.rejected} detection(s) rejected: fitting score "
                                  f"below --min-score {min_score:g}")
                fits = kept
            for k, (box, result) in enumerate(fits):
                name = image_path.stem if len(fits) == 1 else f"{image_path.stem}_{k + 1}"
                faces.faces.append(FittedFace(name, tuple(box), result))
            files += _write_image_outputs(tmp, faces, image, fitter, n_points, annotate,
                                          init if table is None else "boxes")
            run_images.append(faces)
            report(i + 1, len(images))
    return FitRun(run_images, Path(output), [Path(output) / f for f in files])


def _face_json(face: FittedFace, n_points: int) -> dict[str, Any]:
    r = face.result
    pitch, yaw, roll = (float(v) for v in np.asarray(r.pose_deg, dtype=np.float64))
    return {"name": face.name, "pts": f"{face.name}.pts",
            "box": [round(float(v), 3) for v in face.box],
            "points": np.round(select_points(r.points, n_points), 4).tolist(),
            "pitch_deg": pitch, "yaw_deg": yaw, "roll_deg": roll,
            "score": float(r.score), "view": str(r.view), "n_iter": int(r.n_iter)}


def _write_image_outputs(folder: Path, faces: ImageFaces, image: np.ndarray, fitter: str,
                         n_points: int, annotate: bool, init: str) -> list[str]:
    written = []
    for face in faces.faces:
        write_pts(folder / f"{face.name}.pts", select_points(face.result.points, n_points))
        written.append(f"{face.name}.pts")
    doc = {"image": str(faces.image_path), "width": faces.size[0], "height": faces.size[1],
           "fitter": fitter, "init": init, "n_points": n_points,
           "points_convention": "(x, y) pixels, 0-based (the .pts files are 1-based)",
           "faces": [_face_json(f, n_points) for f in faces.faces]}
    if faces.note:
        doc["note"] = faces.note
    json_name = f"{faces.image_path.stem}.json"
    (folder / json_name).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    written.append(json_name)
    if annotate:
        (folder / "annotated").mkdir(exist_ok=True)
        name = f"annotated/{faces.image_path.stem}.jpg"
        write_image(folder / name, draw_faces(image, faces.faces, n_points))
        written.append(name)
    return written


def draw_faces(image: np.ndarray, faces: Sequence[FittedFace], n_points: int = 68
               ) -> np.ndarray:
    """The image with each face's box, points and pose axis drawn.

    The axis starts at the nose tip (landmark 30): red = the head's x axis, green = y,
    blue = the direction the face looks in (its projection grows with |yaw| and |pitch|).

    Returns
    -------
    (H, W, 3) uint8 BGR
    """
    from frogcli.models.pdm import rotation_matrix

    canvas = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()
    for face in faces:
        r = face.result
        x, y, w, h = face.box
        size = max(w, h)
        thick = max(1, round(size / 120))
        cv2.rectangle(canvas, (round(x), round(y)), (round(x + w), round(y + h)),
                      (200, 200, 200), thick, cv2.LINE_AA)
        for px, py in select_points(r.points, n_points):
            cv2.circle(canvas, (round(px), round(py)), max(1, round(size / 80)), (0, 255, 255),
                       -1, cv2.LINE_AA)
        rot = rotation_matrix(*np.radians(np.asarray(r.pose_deg, dtype=np.float64)))
        origin = np.asarray(r.points[30], dtype=np.float64)
        for axis, colour in zip(range(3), ((0, 0, 255), (0, 200, 0), (255, 64, 0)),
                                strict=True):
            tip = origin + 0.5 * size * rot[:2, axis]
            cv2.arrowedLine(canvas, (round(origin[0]), round(origin[1])),
                            (round(tip[0]), round(tip[1])), colour, thick + 1, cv2.LINE_AA,
                            tipLength=0.15)
        cv2.putText(canvas, f"{face.name} {r.view}", (round(x), max(12, round(y) - 4)),
                    cv2.FONT_HERSHEY_SIMPLEX, max(0.35, size / 300), (255, 255, 255), thick,
                    cv2.LINE_AA)
    return canvas
