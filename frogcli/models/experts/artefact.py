"""The orientation experts' file: the ``orientation-experts`` HDF5 artefact, one format.

What a trained model writes (SVM and term weights, the learned term's dictionaries, the
calibration, the window and HOG layout as root attributes) and how it is read back and
checked. Separate from the model so that the file's layout is read in one place; a change of
it bumps ``EXPERTS_FORMAT_VERSION`` and retrains the shipped model.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from frogcli.errors import ArtefactError, ConfigError
from frogcli.features.hog import HogParams, WindowConvention
from frogcli.features.learned import PatchDictionary, PatchDictionaryParams
from frogcli.io.artefacts import Artefact, read_artefact, resolve_model_path
from frogcli.models.experts.config import ExpertsModelConfig
from frogcli.models.experts.mixture import EXPERT_ANGLES_DEG, EXPERT_NAMES

if TYPE_CHECKING:
    from frogcli.models.experts.model import OrientationExperts

EXPERTS_FORMAT = "orientation-experts"
#: The one layout this frog reads and writes: an older or newer file is a one-line error.
EXPERTS_FORMAT_VERSION = 5
#: File name of the shipped default model in the package's resources/models/.
DEFAULT_FILE = "experts-default.h5"
_FIX = "retrain with frog train-experts -o experts.h5, or pass --experts default"


def experts_artefact(model: OrientationExperts, provenance: dict | None = None,
                     metrics: dict | None = None, config: dict | None = None) -> Artefact:
    """The trained ``model`` as an :class:`Artefact` (weights, convention, HOG, calibration)."""
    model._check_fitted()
    cfg = model.config
    arrays = {"svm/coef": model.coef_, "svm/intercept": model.intercept_,
              "calibration/orient_rows": np.asarray(model.orient_rows_, np.int64),
              "calibration/person_coef": model.person_coef_,
              "calibration/person_intercept": np.asarray([model.person_intercept_]),
              "calibration/orient_coef": model.orient_coef_,
              "calibration/orient_intercept": model.orient_intercept_,
              "calibration/orient_split": model.orient_split_,
              "experts/angles_deg": np.asarray(EXPERT_ANGLES_DEG),
              "experts/names": np.asarray(EXPERT_NAMES, dtype=object)}
    if model.term_coef_ is not None:
        arrays["orientation/coef"] = model.term_coef_
        arrays["orientation/intercept"] = model.term_intercept_
    learned_attrs = {}
    for k, (d, coef, intercept) in enumerate(zip(model.learned_, model.learned_coef_,
                                                 model.learned_intercept_, strict=True)):
        arrays.update({f"learned/{k}/mean": d.mean, f"learned/{k}/whiten": d.whiten,
                       f"learned/{k}/centroids": d.centroids, f"learned/{k}/coef": coef,
                       f"learned/{k}/intercept": intercept,
                       f"learned/{k}/box": np.asarray(d.params.box, float),
                       f"learned/{k}/grids": np.asarray(d.params.grids, np.int64)})
    if model.learned_:  # the boxes share the rest of their layout (one config)
        lp = model.learned_[0].params
        learned_attrs = {"learned_boxes": len(model.learned_),
                         "learned_centroids": lp.centroids, "learned_patch": lp.patch,
                         "learned_width": lp.width, "learned_contrast_eps": lp.contrast_eps,
                         "learned_whiten_eps": lp.whiten_eps,
                         "learned_samples": lp.samples,
                         "learned_weight": float(model.learned_weight_)}
    units = {"svm/coef": "1/HOG unit", "experts/angles_deg": "deg"}
    attrs = {"window_width": cfg.window.width, "window_height": cfg.window.height,
             "window_person_fraction": cfg.window.person_fraction,
             "window_aspect_tolerance": cfg.window.aspect_tolerance,
             "hog_block": cfg.hog.block, "hog_stride": cfg.hog.stride,
             "hog_cell": cfg.hog.cell, "hog_nbins": cfg.hog.nbins,
             "sigma_deg": cfg.sigma_deg, "seed": cfg.seed,
             "shared_term": bool(cfg.train.shared_term),
             "n_svm": int(model.n_svm_),
             "orientation_signed": bool(model.orientation_signed_),
             "orientation_head": bool(model.term_head_),
             "orientation_colour_weight": float(model.term_colour_weight_),
             "orientation_detail": int(model.term_detail_),
             "orientation_map": model.term_map_,
             "orientation_map_steps": int(model.term_map_steps_), **learned_attrs}
    return Artefact(format=EXPERTS_FORMAT, format_version=EXPERTS_FORMAT_VERSION,
                    arrays=arrays, units=units, attrs=attrs, config=config or {},
                    provenance=provenance or {},
                    metrics={**getattr(model, "metrics_", {}), **(metrics or {})})


def read_experts(path: Path | str, cls: type[OrientationExperts]) -> OrientationExperts:
    """A ``cls`` read from an ``orientation-experts`` artefact (``"default"``: the shipped
    model).

    Raises
    ------
    ArtefactError
        Missing or foreign file, a format version other than ``EXPERTS_FORMAT_VERSION``
        (naming both, and how to retrain), or missing or inconsistent arrays.
    """
    path = resolve_model_path(path, DEFAULT_FILE, "experts", "frog train-experts")
    art = read_artefact(path, EXPERTS_FORMAT, EXPERTS_FORMAT_VERSION, hint=_FIX,
                        min_version=EXPERTS_FORMAT_VERSION)
    try:
        a, arr = art.attrs, art.arrays
        window = WindowConvention(int(a["window_width"]), int(a["window_height"]),
                                  float(a["window_person_fraction"]),
                                  float(a["window_aspect_tolerance"]))
        hog = HogParams(int(a["hog_block"]), int(a["hog_stride"]), int(a["hog_cell"]),
                        int(a["hog_nbins"]))
        model = cls(ExpertsModelConfig(window=window, hog=hog,
                                       sigma_deg=float(a["sigma_deg"]),
                                       seed=int(a["seed"])))
        model.coef_ = np.asarray(arr["svm/coef"], np.float32)
        model.intercept_ = np.asarray(arr["svm/intercept"], np.float32)
        model.n_svm_ = int(a["n_svm"])
        model.orient_rows_ = np.asarray(arr["calibration/orient_rows"], int)
        model.person_coef_ = np.asarray(arr["calibration/person_coef"], float)
        model.person_intercept_ = float(np.ravel(arr["calibration/person_intercept"])[0])
        model.orient_coef_ = np.asarray(arr["calibration/orient_coef"], float)
        model.orient_intercept_ = np.asarray(arr["calibration/orient_intercept"], float)
        model.orient_split_ = np.asarray(arr["calibration/orient_split"], float)
        if "orientation/coef" in arr:  # trained with train.orientation_term
            model.term_coef_ = np.asarray(arr["orientation/coef"], np.float32)
            model.term_intercept_ = np.asarray(arr["orientation/intercept"], np.float32)
            model.orientation_signed_ = bool(a["orientation_signed"])
            model.term_head_ = bool(a["orientation_head"])
            model.term_colour_weight_ = float(a["orientation_colour_weight"])
            model.term_map_ = str(a["orientation_map"])
            model.term_detail_ = int(a["orientation_detail"])
            model.term_map_steps_ = int(a["orientation_map_steps"])
        for k in range(int(a.get("learned_boxes", 0))):  # with train.orientation_learned
            params = PatchDictionaryParams(
                centroids=int(a["learned_centroids"]), patch=int(a["learned_patch"]),
                width=int(a["learned_width"]),
                box=tuple(float(v) for v in arr[f"learned/{k}/box"]),
                grids=tuple((int(r), int(c)) for r, c in arr[f"learned/{k}/grids"]),
                contrast_eps=float(a["learned_contrast_eps"]),
                whiten_eps=float(a["learned_whiten_eps"]),
                samples=int(a["learned_samples"]))
            model.learned_.append(PatchDictionary(
                params, np.asarray(arr[f"learned/{k}/mean"], np.float32),
                np.asarray(arr[f"learned/{k}/whiten"], np.float32),
                np.asarray(arr[f"learned/{k}/centroids"], np.float32)))
            model.learned_coef_.append(np.asarray(arr[f"learned/{k}/coef"], np.float32))
            model.learned_intercept_.append(
                np.asarray(arr[f"learned/{k}/intercept"], np.float32))
            model.learned_weight_ = float(a["learned_weight"])
    except (KeyError, ConfigError, ValueError) as exc:
        raise ArtefactError(f"{path} is an incomplete orientation-experts artefact "
                            f"({exc}): {_FIX}") from None
    if model.coef_.shape[1] != model._features().n_features:
        raise ArtefactError(f"{path}: SVM weights have {model.coef_.shape[1]} dims, the HOG "
                            f"layout gives {model._features().n_features}: {_FIX}")
    for d, coef in zip(model.learned_, model.learned_coef_, strict=True):
        if coef.shape[1] != d.n_features:
            raise ArtefactError(f"{path}: a box of the learned term has {coef.shape[1]} "
                                f"weights per class, its codes {d.n_features} dims: {_FIX}")
    model.metrics_ = dict(art.metrics)
    model.term_temperature_ = float(model.metrics_.get("orientation_temperature", 1.0))
    model.provenance_ = dict(art.provenance)
    return model
