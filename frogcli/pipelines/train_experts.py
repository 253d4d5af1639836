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

import numpy as np

from frogcli.errors import ConfigError
from frogcli.evaluation.detection import daimler_scores, miss_rate_curve
from frogcli.evaluation.orientation import OrientationScores, orientation_scores
from frogcli.features.hog import HogFeatures, HogParams, WindowConvention
from frogcli.features.windows import sample_windows
from frogcli.io.peds import (
    INRIA_ORIENTATIONS,
    PersonWindows,
    from_inria,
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
        Folder holding the three sets; empty: ``$FROG_SHARED_DATA/peds``, else
        ``../shared/data/peds`` beside the repository.
    inria, viper, negatives : str
        Sub-folders (or absolute paths): INRIA 96×160 crops, orientation-labelled tight
        crops with ``labels.csv``, person-free images.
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
    inria_orientation: str = "default"

    def folder(self, which: Literal["inria", "viper", "negatives"]) -> Path:
        """The resolved folder of one set."""
        sub = Path(getattr(self, which))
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
class ExpertsConfig:
    """Configuration of ``frog train-experts`` (``configs/experts.yaml``)."""

    data: DataSection = field(default_factory=DataSection)
    split: SplitSection = field(default_factory=SplitSection)
    window: WindowConvention = field(default_factory=WindowConvention)
    hog: HogParams = field(default_factory=HogParams)
    train: TrainSection = field(default_factory=TrainSection)
    calibration: CalibrationSection = field(default_factory=CalibrationSection)
    sigma_deg: float = 45.0
    seed: int = 0

    def model_config(self) -> ExpertsModelConfig:
        """The sections the model uses."""
        return ExpertsModelConfig(window=self.window, hog=self.hog, train=self.train,
                                  calibration=self.calibration, sigma_deg=self.sigma_deg,
                                  seed=self.seed)


@dataclass(frozen=True)
class ExpertsData:
    """The three parts of the data.

    Attributes
    ----------
    fit, calib, val : PersonWindows
        People (flipped copies included).
    fit_negatives, calib_negatives, val_negatives : list of (H, W, 3) uint8
        Person-free images.
    counts : dict
        Crops and images per set and part.
    """

    fit: PersonWindows
    calib: PersonWindows
    val: PersonWindows
    fit_negatives: list[np.ndarray]
    calib_negatives: list[np.ndarray]
    val_negatives: list[np.ndarray]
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
    images, names = read_negative_images(data.folder("negatives"))
    fractions = (split.val_fraction, split.calib_fraction)
    part_i = split_groups(inria.groups, fractions, split.seed)
    part_v = split_groups(viper.groups, fractions, split.seed)
    part_n = split_groups(np.asarray(names), (split.neg_val_fraction, split.neg_calib_fraction),
                          split.seed)

    def people(k: int) -> PersonWindows:
        both = PersonWindows.concat([inria.subset(part_i == k), viper.subset(part_v == k)])
        return PersonWindows.concat([both, both.flipped()])

    def negs(k: int) -> list[np.ndarray]:
        return [images[i] for i in np.flatnonzero(part_n == k)]

    counts = {"inria_crops": len(inria), "viper_crops": len(viper),
              "inria_labelled": int((~np.isnan(inria.angles_deg)).sum()),
              "negative_images": len(images)}
    for k, name in enumerate(("fit", "val", "calib")):
        counts[f"{name}_inria"] = int((part_i == k).sum())
        counts[f"{name}_viper"] = int((part_v == k).sum())
        counts[f"{name}_negative_images"] = int((part_n == k).sum())
    return ExpertsData(people(0), people(2), people(1), negs(0), negs(2), negs(1), counts)


def validate(model: OrientationExperts, people: PersonWindows, negative_images: list[np.ndarray],
             n_negatives: int, seed: int) -> dict[str, Any]:
    """Miss rates at FPPW 1e-3 / 1e-2 (with OpenCV's Daimler detector on the same windows)
    and orientation errors of ``model`` on held-out people and background images."""
    negs = sample_windows(negative_images, n_negatives, model.window,
                          np.random.default_rng(seed))
    out_pos = model.predict(people.windows, detail=people.detail)
    curve = miss_rate_curve(out_pos.person_probability, model.person_probability(negs))
    result: dict[str, Any] = {
        "val_people": len(people), "val_negative_windows": n_negatives,
        "miss_rate_fppw_1e-3": curve.miss_at(1e-3), "miss_rate_fppw_1e-2": curve.miss_at(1e-2),
        "auc": curve.auc(),
    }
    daimler = _daimler_on(model.window, people.windows, negs)
    if daimler is not None:
        peer = miss_rate_curve(daimler[0], daimler[1])
        result.update({"daimler_miss_rate_fppw_1e-3": peer.miss_at(1e-3),
                       "daimler_miss_rate_fppw_1e-2": peer.miss_at(1e-2),
                       "daimler_auc": peer.auc()})
    for prefix, scores in orientation_by_source(out_pos.orientation_deg, people).items():
        result.update({f"{prefix}orientation_{k}": v for k, v in scores.to_dict().items()})
    return result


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


def _daimler_on(window: WindowConvention, pos: np.ndarray,
                neg: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Daimler detector scores; its 48×96 layout needs 48×96 windows (else ``None``)."""
    if (window.width, window.height) != (48, 96):
        return None
    daimler = HogFeatures(window, HogParams())
    return daimler_scores(daimler.compute(pos)), daimler_scores(daimler.compute(neg))


def train_experts(config: ExpertsConfig, progress: StageProgress | None = None) -> TrainedExperts:
    """Train, calibrate and validate orientation experts as ``config`` says."""
    report = progress or (lambda stage, done, total: None)
    report("reading data", 0, 1)
    data = load_experts_data(config)
    report("reading data", 1, 1)
    model = OrientationExperts(config.model_config())
    model.fit(data.fit, data.fit_negatives, data.calib, data.calib_negatives, report)
    report("validation", 0, 1)
    validation = validate(model, data.val, data.val_negatives, config.split.val_negatives,
                          config.split.seed + 1) if len(data.val) else {}
    report("validation", 1, 1)
    provenance = {"data_root": str(config.data.root_path()),
                  "inria": str(config.data.folder("inria")),
                  "viper": str(config.data.folder("viper")),
                  "negatives": str(config.data.folder("negatives")),
                  "seed": config.seed, "split_seed": config.split.seed,
                  "licence": "trained on INRIA Person (research use), VIPeR/PETA (research "
                             "use, non-commercial), OpenCV samples (Apache-2.0)",
                  **data.counts}
    return TrainedExperts(model, provenance, validation)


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
