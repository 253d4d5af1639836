"""``frog train-experts``: read the pedestrian data, split it, train, calibrate and validate.

Splits never share a group: INRIA crops by source image, VIPeR crops by person, negative
images by image. Three parts: *fit* (SVMs and bootstrapping), *calibration* (Platt scalings,
held out from the fit) and *validation* (reported only, never used to choose weights).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from frogcli.errors import ConfigError, DataError
from frogcli.evaluation.detection import daimler_scores, miss_rate_curve
from frogcli.evaluation.orientation import OrientationScores, orientation_scores
from frogcli.features.hog import HogFeatures, HogParams, WindowConvention, to_model_window
from frogcli.features.windows import sample_windows
from frogcli.io.images import read_image
from frogcli.io.peds import (
    INRIA_ORIENTATIONS,
    PersonWindows,
    from_inria,
    list_images,
    read_inria_crops,
    read_negative_images,
    read_orientation_crops,
    read_orientation_labels,
    split_groups,
    viper_group,
    with_orientations,
)
from frogcli.models.experts import (
    CalibrationSection,
    ExpertsModelConfig,
    OrientationExperts,
    StageProgress,
    TrainSection,
)

REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class DataSection:
    """Where the training data is.

    Attributes
    ----------
    root : str
        Folder holding the sets; empty: ``$FROG_SHARED_DATA/peds``, else
        ``../shared/data/peds`` beside the repository.
    inria, viper, negatives : str
        Sub-folders (or absolute paths): INRIA 96×160 crops, orientation-labelled tight
        crops with ``labels.csv``, person-free images (grey ones are read as three equal
        channels).
    extra_negatives : tuple of str
        More negative sources, skipped when absent (the provenance lists them under
        ``skipped_negative_sources``): folders of person-free images, or MOTChallenge
        sequences (``gt/gt.txt``, frames in ``seqinfo.ini``'s ``imDir``, else ``img1/``)
        whose frames give person-free strips: the columns outside every ground-truth box
        widened by ``frame_dilation`` of its width on each side, at least
        ``frame_min_width`` px wide (split by frame).
    frame_dilation : float
    frame_min_width : int
    street_negatives : int
        Person-free generated streets (``frogcli.synth.sequence``: building fronts, crates,
        posts, bins, pillars, standing signs), 640×480, seeded by ``seed``: one source.
    inria_orientation : str
        Body orientations of INRIA crops, a CSV ``file, orientation_deg``: ``default`` is
        our annotation shipped with the package (``frogcli.io.peds.INRIA_ORIENTATIONS``;
        the crops of it that are in ``inria``), a path (every listed crop must be in
        ``inria``), or empty for none. The orientation crops come from one campus and two
        cameras, one seeing nearly only fronts and the other nearly only backs; without
        other people the orientation term tells the cameras apart instead of the body.
    """

    root: str = ""
    inria: str = "inria-pos"
    viper: str = "viper-orientation"
    negatives: str = "negatives"
    extra_negatives: tuple[str, ...] = ()
    frame_dilation: float = 0.25
    frame_min_width: int = 48
    street_negatives: int = 0
    inria_orientation: str = "default"

    def __post_init__(self) -> None:
        if self.frame_dilation < 0 or self.frame_min_width < 16 or self.street_negatives < 0:
            raise ConfigError("data.frame_dilation must be >= 0, data.frame_min_width >= 16, "
                              "data.street_negatives >= 0")

    def folder(self, which: Literal["inria", "viper", "negatives"] | str) -> Path:
        """The resolved folder of one set (``"inria"``, ``"viper"``, ``"negatives"``) or of
        another sub-folder or absolute path (an extra negative source)."""
        sub = Path(getattr(self, which) if which in ("inria", "viper", "negatives")
                   else which)
        if sub.is_absolute():
            return sub
        return self.root_path() / sub

    def root_path(self) -> Path:
        """The resolved data root."""
        if self.root:
            return Path(self.root)
        env = os.environ.get("FROG_SHARED_DATA")
        return (Path(env) if env else REPO.parent / "shared" / "data") / "peds"


@dataclass(frozen=True)
class SplitSection:
    """Validation and calibration splits (by person / source image / negative image).

    Attributes
    ----------
    val_fraction, calib_fraction : float
        Share of the people groups held out for validation and for calibration.
    neg_val_fraction, neg_calib_fraction : float
        Share of the negative images held out for validation and calibration.
    val_negatives : int
        Random background windows sampled from the validation images (FPPW denominator).
    seed : int
    """

    val_fraction: float = 0.2
    calib_fraction: float = 0.15
    neg_val_fraction: float = 0.25
    neg_calib_fraction: float = 0.15
    val_negatives: int = 50000
    seed: int = 0

    def __post_init__(self) -> None:
        if not (0 <= self.val_fraction < 1 and 0 < self.calib_fraction < 1
                and self.val_fraction + self.calib_fraction < 0.9):
            raise ConfigError("split.val_fraction + split.calib_fraction must stay below 0.9 "
                              "(calib_fraction > 0)")


@dataclass(frozen=True)
class CompositeSection:
    """Orientation people on backgrounds they were not taken on.

    The orientation crops come from two cameras, one seeing nearly only fronts and the other
    nearly only backs, so an orientation term learns the cameras' backgrounds too: VIPeR
    people pasted onto a street were mostly called "front". Each labelled tight crop is
    also pasted (its soft person mask, ``frogcli.synth.sequence.person_mask``) onto random
    windows of the colour person-free images of its part (grey ones would teach the colour
    terms grey backgrounds), slightly mis-scaled and shifted as a detector's window is; the
    orientation term learns from these copies beside the untouched crops.

    Attributes
    ----------
    copies : int
        Pasted copies of every labelled tight crop for the orientation term (0: none).
    scale_jitter : float
        The person's height in the window is ``person_fraction`` times a factor drawn
        uniformly in ``1 ± scale_jitter``.
    shift_jitter : float
        Its centre moves by up to this share of the window's width in x and of its height
        in y.
    val_copies : int
        Pasted copies of every validation crop (seeded by ``split.seed``): the validation's
        ``composite_orientation_*``.
    """

    copies: int = 0
    scale_jitter: float = 0.08
    shift_jitter: float = 0.04
    val_copies: int = 1

    def __post_init__(self) -> None:
        if self.copies < 0 or self.val_copies < 0 or not 0 <= self.scale_jitter < 0.5 \
                or not 0 <= self.shift_jitter < 0.25:
            raise ConfigError("composite.copies and val_copies must be >= 0, "
                              "composite.scale_jitter in [0, 0.5), shift_jitter in [0, 0.25)")


@dataclass(frozen=True)
class ExpertsConfig:
    """Configuration of ``frog train-experts`` (``configs/experts.yaml``)."""

    data: DataSection = field(default_factory=DataSection)
    split: SplitSection = field(default_factory=SplitSection)
    window: WindowConvention = field(default_factory=WindowConvention)
    hog: HogParams = field(default_factory=HogParams)
    train: TrainSection = field(default_factory=TrainSection)
    composite: CompositeSection = field(default_factory=CompositeSection)
    calibration: CalibrationSection = field(default_factory=CalibrationSection)
    sigma_deg: float = 45.0
    seed: int = 0

    def model_config(self) -> ExpertsModelConfig:
        """The sections the model uses."""
        return ExpertsModelConfig(window=self.window, hog=self.hog, train=self.train,
                                  calibration=self.calibration, sigma_deg=self.sigma_deg,
                                  seed=self.seed)


@dataclass(frozen=True)
class NegativeSource:
    """One kind of person-free background, split by image (or frame).

    Attributes
    ----------
    name : str
        The folder's name, or ``street`` for the generated streets.
    fit, calib, val : list of (H, W, 3) uint8
    """

    name: str
    fit: list[np.ndarray]
    calib: list[np.ndarray]
    val: list[np.ndarray]


@dataclass(frozen=True)
class ExpertsData:
    """The three parts of the data.

    Attributes
    ----------
    fit, calib, val : PersonWindows
        People (flipped copies included).
    fit_negatives, calib_negatives, val_negatives : list of (H, W, 3) uint8
        Person-free images of every source.
    sources : tuple of NegativeSource
        The same images by source.
    counts : dict
        Crops and images per set and part.
    """

    fit: PersonWindows
    calib: PersonWindows
    val: PersonWindows
    fit_negatives: list[np.ndarray]
    calib_negatives: list[np.ndarray]
    val_negatives: list[np.ndarray]
    sources: tuple[NegativeSource, ...]
    counts: dict[str, Any]


@dataclass(frozen=True)
class TrainedExperts:
    """A trained model with where it came from and how it did on validation."""

    model: OrientationExperts
    provenance: dict[str, Any]
    validation: dict[str, Any]


def load_experts_data(config: ExpertsConfig) -> ExpertsData:
    """Read and split the people and negative images (flipped people added to every part)."""
    data, split = config.data, config.split
    detail = config.train.term_detail
    inria = read_inria_crops(data.folder("inria"), config.window, detail)
    if data.inria_orientation:
        default = data.inria_orientation == "default"
        inria = with_orientations(inria, INRIA_ORIENTATIONS if default
                                  else Path(data.inria_orientation), strict=not default)
    viper = read_orientation_crops(data.folder("viper"), config.window, tight=True,
                                   detail=detail)
    fractions = (split.val_fraction, split.calib_fraction)
    part_i = split_groups(inria.groups, fractions, split.seed)
    part_v = split_groups(viper.groups, fractions, split.seed)

    def people(k: int) -> PersonWindows:
        both = PersonWindows.concat([inria.subset(part_i == k), viper.subset(part_v == k)])
        return PersonWindows.concat([both, both.flipped()])

    sources = load_negative_sources(config)
    counts: dict[str, Any] = {"inria_crops": len(inria), "viper_crops": len(viper),
                              "inria_labelled": int((~np.isnan(inria.angles_deg)).sum()),
                              "negative_images": sum(len(s.fit) + len(s.calib) + len(s.val)
                                                     for s in sources)}
    for k, name in enumerate(("fit", "val", "calib")):
        counts[f"{name}_inria"] = int((part_i == k).sum())
        counts[f"{name}_viper"] = int((part_v == k).sum())
        counts[f"{name}_negative_images"] = sum(len(getattr(s, name)) for s in sources)
    counts["negative_sources"] = {s.name: [len(s.fit), len(s.calib), len(s.val)]
                                  for s in sources}
    return ExpertsData(people(0), people(2), people(1), [i for s in sources for i in s.fit],
                       [i for s in sources for i in s.calib], [i for s in sources for i in s.val],
                       tuple(sources), counts)


def load_negative_sources(config: ExpertsConfig) -> list[NegativeSource]:
    """The person-free images of every source of ``config.data``, each split by image
    (``split.neg_val_fraction``, ``split.neg_calib_fraction``; the same rule per source, so
    a source's split does not change when others are added).

    Raises
    ------
    DataError
        A folder is missing or holds no image; a sequence has no ground truth.
    """
    data, split = config.data, config.split
    found: list[tuple[str, list[np.ndarray], list[str]]] = []
    for sub in (data.negatives, *data.extra_negatives):
        folder = data.folder(sub)
        if sub != data.negatives and not folder.exists():
            continue
        if (folder / "gt" / "gt.txt").is_file():
            strips, frames = person_free_strips(folder, data.frame_dilation,
                                                data.frame_min_width)
            found.append((folder.name, strips, frames))
        else:
            images, names = read_negative_images(folder)
            found.append((folder.name, images, names))
    if data.street_negatives:
        found.append(("street", street_backgrounds(data.street_negatives, config.seed),
                      [f"street{k:03d}" for k in range(data.street_negatives)]))
    out = []
    for name, images, groups in found:
        part = split_groups(np.asarray(groups), (split.neg_val_fraction,
                                                 split.neg_calib_fraction), split.seed)
        out.append(NegativeSource(name, *([images[i] for i in np.flatnonzero(part == k)]
                                          for k in (0, 2, 1))))
    return out


def person_free_strips(folder: Path, dilation: float = 0.25, min_width: int = 48
                       ) -> tuple[list[np.ndarray], list[str]]:
    """Full-height strips of a MOTChallenge sequence's frames that no person reaches.

    Every ground-truth box of a frame (ignore regions too) is widened by ``dilation`` times
    its width on each side; the columns outside all of them form the strips, those at least
    ``min_width`` px wide are kept. Frame numbers come from the image file names.

    Returns
    -------
    strips : list of (H, w, 3) uint8
    frames : list of str
        The frame file each strip comes from (its split group).

    Raises
    ------
    DataError
        No ``gt/gt.txt`` or no image folder.
    """
    from frogcli.evaluation.mot import read_mot, read_seqinfo

    folder = Path(folder)
    info = read_seqinfo(folder / "seqinfo.ini")
    images = list_images(folder / info.get("imDir", "img1"))
    gt = read_mot(folder / "gt" / "gt.txt", "ground truth")
    strips, frames = [], []
    for path in images:
        try:
            number = int(path.stem)
        except ValueError:
            raise DataError(f"{path}: a MOTChallenge frame is named by its number "
                            "(000001.jpg): rename the frames") from None
        image = read_image(path)
        free = np.ones(image.shape[1], bool)
        for x, _, w, _ in gt.boxes[gt.frames == number]:
            lo, hi = int(np.floor(x - dilation * w)), int(np.ceil(x + (1 + dilation) * w))
            free[max(lo, 0):max(hi, 0)] = False
        edges = np.flatnonzero(np.diff(np.r_[0, free.astype(np.int8), 0]))
        for x0, x1 in zip(edges[::2], edges[1::2], strict=True):
            if x1 - x0 >= min_width:
                strips.append(np.ascontiguousarray(image[:, x0:x1]))
                frames.append(path.name)
    return strips, frames


def street_backgrounds(count: int, seed: int, size: tuple[int, int] = (640, 480)
                       ) -> list[np.ndarray]:
    """``count`` person-free generated streets (the scenes of ``frog synth
    stereo-sequence`` without people: fronts, crates, posts, bins, pillars, signs), left
    view with the sensor's blur and noise. The same seed, the same images."""
    from frogcli.synth.sequence import (
        RigConfig,
        SceneConfig,
        SensorConfig,
        apply_sensor,
        random_street,
        render_street,
        rig_pose,
        sequence_camera,
    )

    rig = RigConfig()
    camera, pose = sequence_camera(size, rig), rig_pose(rig)
    out = []
    for child in np.random.SeedSequence([seed, 23]).spawn(count):
        rng = np.random.default_rng(child)
        view = render_street(random_street(SceneConfig(), camera, rng), camera, pose)
        out.append(apply_sensor(view.image, 1.0, SensorConfig(), rng))
    return out


def composite_people(config: ExpertsConfig, people: PersonWindows,
                     backgrounds: list[np.ndarray], copies: int, rng: np.random.Generator
                     ) -> PersonWindows:
    """The labelled tight crops among ``people`` pasted onto random background windows
    (see ``CompositeSection``), ``copies`` times each, and their mirror images.

    Parameters
    ----------
    people : PersonWindows
        A part of ``load_experts_data`` (its unflipped first half is read again from the
        orientation folder: the tight crops and their masks).
    backgrounds : list of (H, W, 3) uint8
        Person-free images; grey ones are left out.
    copies : int
    rng : numpy.random.Generator

    Returns
    -------
    PersonWindows
        Model-size windows (and ``detail`` ones when ``people`` have them), the crops'
        groups, angles and names; empty when nothing is labelled or no colour image is
        given.
    """
    from frogcli.synth.sequence import person_mask

    colour = [b for b in backgrounds if not is_grey(b)]
    half = people.subset(np.arange(len(people) // 2))
    rows = np.flatnonzero(~from_inria(half.groups) & ~np.isnan(half.angles_deg))
    if not colour or copies < 1 or not len(rows):
        return people.subset(np.zeros(0, int))
    folder = config.data.folder("viper")
    large = None if people.detail is None else \
        config.window.scaled(people.detail.shape[2] // config.window.width)
    windows, details, keep = [], [], []
    for i in rows:
        crop = read_image(folder / str(half.names[i]))
        mask = person_mask(crop)
        for _ in range(copies):
            pasted = paste_person(crop, mask, colour[int(rng.integers(len(colour)))],
                                  config.window.person_fraction, config.composite, rng)
            windows.append(to_model_window(pasted, config.window))
            if large is not None:
                details.append(to_model_window(pasted, large))
            keep.append(i)
    keep_rows = np.asarray(keep, int)
    out = PersonWindows(np.stack(windows), half.groups[keep_rows], half.angles_deg[keep_rows],
                        half.names[keep_rows], np.stack(details) if details else None)
    return PersonWindows.concat([out, out.flipped()])


def paste_person(crop: np.ndarray, mask: np.ndarray, background: np.ndarray,
                 person_fraction: float, jitter: CompositeSection,
                 rng: np.random.Generator) -> np.ndarray:
    """A 1:2 window of a random part of ``background`` with the tight person ``crop``
    blended in by its soft ``mask``: the person ``person_fraction`` of the window's height
    (times ``1 ± scale_jitter``), centred (± ``shift_jitter``).

    Parameters
    ----------
    crop : (h, w, 3) uint8
        Tight person crop (the person fills its height).
    mask : (h, w) float32 in [0, 1]
    background : (H, W, 3) uint8

    Returns
    -------
    window : (wh, wh / 2, 3) uint8, the size ``tight_crop_to_window`` gives the crop
    """
    h, w = crop.shape[:2]
    ww = max(round(h / person_fraction) // 2, w)
    wh = 2 * ww
    bh, bw = background.shape[:2]
    top = min(bh, 2 * bw)
    side = int(np.exp(rng.uniform(np.log(min(wh, top)), np.log(top))))
    x = int(rng.integers(0, bw - side // 2 + 1))
    y = int(rng.integers(0, bh - side + 1))
    part = background[y:y + side, x:x + max(side // 2, 1)]
    interp = cv2.INTER_AREA if side > wh else cv2.INTER_LINEAR
    canvas = cv2.resize(part, (ww, wh), interpolation=interp).astype(np.float32)
    scale = (wh * person_fraction / h) * (1.0 + rng.uniform(-1, 1) * jitter.scale_jitter)
    cx = ww / 2 + rng.uniform(-1, 1) * jitter.shift_jitter * ww
    cy = wh / 2 + rng.uniform(-1, 1) * jitter.shift_jitter * wh
    m = np.float32([[scale, 0, cx - scale * w / 2], [0, scale, cy - scale * h / 2]])
    person = cv2.warpAffine(crop, m, (ww, wh), flags=cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
    alpha = cv2.warpAffine(mask, m, (ww, wh), flags=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=0)[..., None]
    return np.clip(canvas * (1 - alpha) + person * alpha + 0.5, 0, 255).astype(np.uint8)


def is_grey(image: np.ndarray) -> bool:
    """Whether a BGR image's three channels are equal (a grey image read as colour)."""
    return image.ndim == 2 or bool(np.array_equal(image[..., 0], image[..., 1])
                                   and np.array_equal(image[..., 1], image[..., 2]))


def validate(model: OrientationExperts, people: PersonWindows, negative_images: list[np.ndarray],
             n_negatives: int, seed: int, sources: tuple[NegativeSource, ...] = (),
             composites: PersonWindows | None = None) -> dict[str, Any]:
    """Miss rates at FPPW 1e-3 / 1e-2 (with OpenCV's Daimler detector on the same windows)
    and orientation errors of ``model`` on held-out people and background images.

    The top-level miss rates are against ``n_negatives`` windows of all
    ``negative_images``; ``result["sources"][name]`` against ``n_negatives`` windows of each
    source's validation images alone. ``composites`` (validation people pasted onto other
    backgrounds, ``composite_people``) give the ``composite_orientation_*`` errors.
    """
    out_pos = model.predict(people.windows, detail=people.detail)
    hog = HogFeatures(model.window, HogParams()) if (model.window.width,
                                                    model.window.height) == (48, 96) else None
    x_pos = None if hog is None else hog.compute(people.windows)
    result: dict[str, Any] = {"val_people": len(people), "val_negative_windows": n_negatives}
    result.update(_miss_rates(model, out_pos.person_probability, x_pos, negative_images,
                              n_negatives, seed))
    if sources:
        result["sources"] = {
            src.name: {"val_images": len(src.val), **_miss_rates(
                model, out_pos.person_probability, x_pos, src.val, n_negatives, seed + 1 + k)}
            for k, src in enumerate(sources) if src.val}
    for prefix, scores in orientation_by_source(out_pos.orientation_deg, people).items():
        result.update({f"{prefix}orientation_{k}": v for k, v in scores.to_dict().items()})
    if composites is not None and len(composites):
        pasted = model.predict(composites.windows, detail=composites.detail)
        scores = orientation_scores(pasted.orientation_deg, composites.angles_deg)
        result.update({f"composite_orientation_{k}": v for k, v in scores.to_dict().items()})
    return result


def _miss_rates(model: OrientationExperts, pos_probability: np.ndarray,
                x_pos: np.ndarray | None, images: list[np.ndarray], n: int, seed: int
                ) -> dict[str, float]:
    """Miss rates and AUC of the people's P(person) against ``n`` random windows of
    ``images``, and of OpenCV's Daimler detector (``x_pos``: the people's Daimler-layout
    HOG, None for another window size)."""
    negs = sample_windows(images, n, model.window, np.random.default_rng(seed))
    curve = miss_rate_curve(pos_probability, model.person_probability(negs))
    out = {"miss_rate_fppw_1e-3": curve.miss_at(1e-3), "miss_rate_fppw_1e-2": curve.miss_at(1e-2),
           "auc": curve.auc()}
    if x_pos is not None:
        hog = HogFeatures(model.window, HogParams())
        peer = miss_rate_curve(daimler_scores(x_pos), daimler_scores(hog.compute(negs)))
        out.update({"daimler_miss_rate_fppw_1e-3": peer.miss_at(1e-3),
                    "daimler_miss_rate_fppw_1e-2": peer.miss_at(1e-2),
                    "daimler_auc": peer.auc()})
    return out


def orientation_by_source(estimates_deg: np.ndarray, people: PersonWindows
                          ) -> dict[str, OrientationScores]:
    """Orientation scores of ``estimates_deg`` (one per person) against the labelled people,
    per source: ``""`` the orientation crops (VIPeR: the issue's measure), ``"inria_"`` the
    annotated INRIA crops; a source without labelled people is left out."""
    labelled = ~np.isnan(people.angles_deg)
    inria = from_inria(people.groups)
    return {prefix: orientation_scores(estimates_deg[rows], people.angles_deg[rows])
            for prefix, rows in (("", labelled & ~inria), ("inria_", labelled & inria))
            if rows.any()}


def train_experts(config: ExpertsConfig, progress: StageProgress | None = None) -> TrainedExperts:
    """Train, calibrate and validate orientation experts as ``config`` says."""
    report = progress or (lambda stage, done, total: None)
    report("reading data", 0, 1)
    data = load_experts_data(config)
    report("reading data", 1, 1)
    report("pasting people onto backgrounds", 0, 1)
    rng = np.random.default_rng([config.seed, 1])
    parts = [data.fit, data.calib] if config.train.orientation_with_calib else [data.fit]
    pasted = PersonWindows.concat([composite_people(
        config, part, data.fit_negatives + data.calib_negatives, config.composite.copies, rng)
        for part in parts])
    val_pasted = validation_composites(config, data)
    report("pasting people onto backgrounds", 1, 1)
    model = OrientationExperts(config.model_config())
    model.fit(data.fit, data.fit_negatives, data.calib, data.calib_negatives, report,
              term_people=pasted)
    report("validation", 0, 1)
    validation = validate(model, data.val, data.val_negatives, config.split.val_negatives,
                          config.split.seed + 1, data.sources, val_pasted) \
        if len(data.val) else {}
    report("validation", 1, 1)
    provenance = {"data_root": str(config.data.root_path()),
                  "inria": str(config.data.folder("inria")),
                  "viper": str(config.data.folder("viper")),
                  "negatives": str(config.data.folder("negatives")),
                  "extra_negatives": [str(config.data.folder(n))
                                      for n in config.data.extra_negatives],
                  "skipped_negative_sources": [str(config.data.folder(n))
                                               for n in config.data.extra_negatives
                                               if not config.data.folder(n).exists()],
                  "street_negatives": config.data.street_negatives,
                  "pasted_people": len(pasted), "val_pasted_people": len(val_pasted),
                  "seed": config.seed, "split_seed": config.split.seed,
                  "licence": "trained on INRIA Person (research use), VIPeR/PETA (research "
                             "use, non-commercial), OpenCV samples (Apache-2.0), Daimler "
                             "pedestrian benchmark negatives and TUD-Campus (research use, "
                             "non-commercial), generated streets",
                  **data.counts}
    return TrainedExperts(model, provenance, validation)


def validation_composites(config: ExpertsConfig, data: ExpertsData) -> PersonWindows:
    """The validation people pasted onto the validation images (``composite.val_copies``
    each, seeded by ``split.seed``): the fixed set of ``composite_orientation_*``."""
    return composite_people(config, data.val, data.val_negatives, config.composite.val_copies,
                            np.random.default_rng([config.split.seed, 2]))


def write_validation_people(config: ExpertsConfig, out: Path, force: bool = False) -> int:
    """Copy the VIPeR crops of the validation split (people the experts trained with this
    config never saw) into ``out`` with their ``labels.csv``: the people of generated
    sequences that test trained experts fairly.

    Returns
    -------
    int
        Crops written.

    Raises
    ------
    DataError
        No VIPeR folder under ``config.data``.
    OutputExistsError
        ``out`` exists and is not empty, without ``force``.
    """
    import shutil

    from frogcli.io.atomic import atomic_dir

    folder = config.data.folder("viper")
    rows = read_orientation_labels(folder)
    ids = np.asarray([viper_group(r) for r in rows])
    parts = split_groups(ids, (config.split.val_fraction, config.split.calib_fraction),
                         config.split.seed)
    lines = ["file,person_id,camera,orientation_deg"]
    with atomic_dir(Path(out), force) as tmp:
        for row, part in zip(rows, parts, strict=True):
            if part == 1:
                shutil.copy(folder / row["file"], tmp / row["file"])
                lines.append(f"{row['file']},{row.get('person_id', '')},"
                             f"{row.get('camera', '')},{row['orientation_deg']}")
        (tmp / "labels.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return len(lines) - 1
