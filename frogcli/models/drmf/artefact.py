"""The ``"drmf"`` artefact: which arrays a DRMF model is stored as, and reading them back.

One format (version :data:`FORMAT_VERSION`, that of the shipped model): until there are
released files to read, a change of the layout bumps the version and an older file is a
one-line error that names both versions and says to retrain. The layout sits apart from the
model so that the fitting code does not change when a file's contents do; it reads and
writes the learnt attributes of a :class:`~frogcli.models.drmf.model.DRMF` (passed in, so
that this module needs no import of the model's).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from frogcli.config import config_to_dict
from frogcli.errors import ArtefactError
from frogcli.io.artefacts import SHIPPED_MODELS, Artefact, read_artefact, resolve_model_path
from frogcli.models.drmf.config import DRMFConfig, config_from_dict, geometry_of
from frogcli.models.drmf.refine import Refiner
from frogcli.models.drmf.views import ViewModel
from frogcli.models.face_detector import FaceDetector
from frogcli.models.patch_experts import PatchExperts
from frogcli.models.pdm import PDM

FORMAT = "drmf"
#: The one version read and written (7: the shipped model's; the versions before it were
#: development formats, none of whose files were released).
FORMAT_VERSION = 7
DEFAULT_MODEL = SHIPPED_MODELS / "drmf-default.h5"
#: How to get a model when there is none.
TRAIN_HINT = "train one with `frog train-drmf --data DIR -o drmf.h5` or use --model default"
#: How to replace a model file that this frog cannot read.
RETRAIN_HINT = "retrain with frog train-drmf --data DIR -o drmf.h5, or use --model default"


def drmf_artefact(model: Any) -> Artefact:
    """The artefact of a fitted :class:`~frogcli.models.drmf.model.DRMF` ``model``.

    Arrays: ``pdm/*``; per view ``views/NAME/`` its experts, yaw (rad), response dictionary
    (``pca/*``, ``pca_fine/*``), cascade (``cascade/weights``, ``bias``, the stages'
    ``appearance`` and ``fine`` flags), appearance PCA and learnt initialisation (``init``);
    the yaw and roll regressors (``yaw/*``, ``roll/*``); the refinement stages
    (``refine/*``, ``refine/aligned/K/*``) and the face detector (``detector/*``, if any).
    """
    arrays: dict[str, np.ndarray] = dict(model.pdm_.to_arrays("pdm/"))
    units = {"pdm/mean": "model units (frontal landmark box side = 1)",
             "pdm/modes": "model units", "pdm/eigenvalues": "model units^2"}
    for view in model.views_:
        pre = f"views/{view.name}/"
        arrays.update(view.experts.to_arrays(pre + "experts/"))
        arrays[pre + "yaw"] = np.array(view.yaw)
        units[pre + "yaw"] = "rad"
        arrays[pre + "pca/mean"] = view.pca_mean
        arrays[pre + "pca/components"] = view.pca_components
        arrays[pre + "pca/n_components"] = view.n_components
        arrays[pre + "cascade/weights"] = view.stage_weights
        arrays[pre + "cascade/bias"] = view.stage_bias
        arrays[pre + "cascade/appearance"] = view.stage_appearance.astype(np.uint8)
        arrays[pre + "appearance/mean"] = view.app_mean
        arrays[pre + "appearance/components"] = view.app_components
        arrays[pre + "init"] = view.init_coef
        arrays[pre + "cascade/fine"] = view.stage_fine.astype(np.uint8)
        arrays[pre + "pca_fine/mean"] = view.fine_pca_mean
        arrays[pre + "pca_fine/components"] = view.fine_pca_components
        arrays[pre + "pca_fine/n_components"] = view.fine_n_components
        units[pre + "init"] = "canvas parameters per [1, log(box w / h)]"
    for name in ("yaw", "roll"):
        arrays[f"{name}/coef"] = getattr(model, f"{name}_coef_")
        arrays[f"{name}/intercept"] = np.array(getattr(model, f"{name}_intercept_"))
        units[f"{name}/coef"] = "rad per unit of the normalised pooled canvas HOG"
        units[f"{name}/intercept"] = "rad"
    refiners = [("refine/", model.refiner_)] if model.refiner_ is not None else []
    refiners += [(f"refine/aligned/{k}/", r) for k, r in enumerate(model.aligned_)]
    for prefix, refiner in refiners:
        more, more_units = refiner.to_arrays(prefix)
        arrays.update(more)
        units.update(more_units)
    if model.detector is not None:
        for key, value in model.detector.to_arrays().items():
            arrays[f"detector/{key}"] = value
    return Artefact(format=FORMAT, format_version=FORMAT_VERSION, arrays=arrays,
                    units=units, config=config_to_dict(model.config),
                    provenance=model.provenance_, metrics=model.metrics_,
                    attrs={"views": ",".join(v.name for v in model.views_)})


def read_drmf(path: str | Path, new_model: Callable[[DRMFConfig], Any]) -> Any:
    """Read a ``"drmf"`` artefact (``"default"``: the shipped model) into ``new_model(config)``.

    Parameters
    ----------
    path : str or Path
    new_model : callable
        Makes the unfitted model of the file's configuration (the DRMF class).

    Returns
    -------
    DRMF
        With its PDM, views, regressors, refinement stages, detector, provenance and metrics.

    Raises
    ------
    ArtefactError
        Missing file, another format, another version than :data:`FORMAT_VERSION` (one line
        naming both and how to retrain), or missing or inconsistent arrays.
    """
    path = resolve_model_path(path, DEFAULT_MODEL.name, "DRMF", "frog train-drmf --data DIR")
    art = read_artefact(path, FORMAT, FORMAT_VERSION, hint=RETRAIN_HINT,
                        min_version=FORMAT_VERSION)
    try:
        config = config_from_dict(DRMFConfig, art.config)
        model = new_model(config)
        a = art.arrays
        model.pdm_ = PDM.from_arrays(a, "pdm/")
        geometry = geometry_of(config)
        names = [n for n in str(art.attrs.get("views", "")).split(",") if n]
        model.views_ = [_read_view(a, name, config) for name in names]
        if not model.views_:
            raise KeyError("views")
        model.yaw_coef_ = np.asarray(a["yaw/coef"], np.float64)
        model.yaw_intercept_ = float(a["yaw/intercept"])
        side = config.reference.canvas // config.views.yaw_pool_px
        if model.yaw_coef_.shape != (side * side * geometry.n_bins,):
            raise ValueError("yaw/coef does not match the canvas and yaw_pool_px")
        model.roll_coef_ = np.asarray(a["roll/coef"], np.float64)
        model.roll_intercept_ = float(a["roll/intercept"])
        if model.roll_coef_.shape != model.yaw_coef_.shape:
            raise ValueError("roll/coef does not match the canvas and yaw_pool_px")
        n_lm = model.pdm_.n_points
        if config.refine.n_stages:
            model.refiner_ = Refiner.from_arrays(a, "refine/", n_lm, geometry.dim,
                                                 config.refine.n_stages)
        model.aligned_ = [
            Refiner.from_arrays(a, f"refine/aligned/{k}/", n_lm, model.aligned_geometry.dim, 1)
            for k in range(config.refine.aligned_stages)]
        det = {k[len("detector/"):]: v for k, v in a.items() if k.startswith("detector/")}
        if det:
            model.detector = FaceDetector.from_arrays(det)
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtefactError(f"{path} is a 'drmf' artefact but incomplete or inconsistent "
                            f"({exc}): {RETRAIN_HINT}") from None
    model.provenance_ = art.provenance
    model.metrics_ = art.metrics
    return model


def _read_view(a: dict[str, np.ndarray], name: str, config: DRMFConfig) -> ViewModel:
    """The view ``name`` of the arrays ``a`` (KeyError or ValueError if incomplete)."""
    pre = f"views/{name}/"
    n_stages = len(a[pre + "cascade/weights"])
    view = ViewModel(
        name=name, yaw=float(a[pre + "yaw"]),
        experts=PatchExperts.from_arrays(a, pre + "experts/", geometry_of(config)),
        pca_mean=np.asarray(a[pre + "pca/mean"], np.float32),
        pca_components=np.asarray(a[pre + "pca/components"], np.float32),
        n_components=np.asarray(a[pre + "pca/n_components"]),
        stage_weights=np.asarray(a[pre + "cascade/weights"], np.float64),
        stage_bias=np.asarray(a[pre + "cascade/bias"], np.float64),
        app_mean=np.asarray(a[pre + "appearance/mean"], np.float32),
        app_components=np.asarray(a[pre + "appearance/components"], np.float32),
        stage_appearance=np.asarray(a[pre + "cascade/appearance"]).astype(bool),
        init_coef=np.asarray(a[pre + "init"], np.float64),
        stage_fine=np.asarray(a[pre + "cascade/fine"]).astype(bool),
        fine_pca_mean=np.asarray(a[pre + "pca_fine/mean"], np.float32),
        fine_pca_components=np.asarray(a[pre + "pca_fine/components"], np.float32),
        fine_n_components=np.asarray(a[pre + "pca_fine/n_components"]))
    if len(view.stage_appearance) != n_stages:
        raise ValueError(f"{pre}cascade/appearance has the wrong length")
    if view.init_coef.shape != (2, view.stage_bias.shape[1]):
        raise ValueError(f"{pre}init has the wrong shape")
    if len(view.stage_fine) != n_stages:
        raise ValueError(f"{pre}cascade/fine has the wrong length")
    if view.stage_fine.any():
        view.fine_experts = view.experts.with_geometry(geometry_of(config, fine=True))
    return view
