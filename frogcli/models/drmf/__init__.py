"""Discriminative Response Map Fitting (Asthana et al., CVPR 2013) and the RLMS baseline.

The model (what was learnt) is a 3-D :class:`~frogcli.models.pdm.PDM` shared by three view
models (left, frontal, right by yaw). Each view has HOG patch experts, a per-landmark PCA
dictionary of response maps, and a cascade of linear regressors from the concatenated
projected responses to the update of 16 parameters (6 rigid + the first 10 non-rigid).

Fitting happens in a canvas: the image is warped once per face so that the frontal mean
placed in the face box has the reference face size (``reference.face_size`` pixels: the larger
side of the frontal mean's landmark box), upright, its model origin at the canvas centre, and
the dense HOG of that canvas is computed once. Every view and iteration reads response maps
from it around the current points; DRMF regresses the parameter update from them, RLMS
(Saragih et al. 2011) moves each point by a kernel mean-shift over its map and solves a
regularised Gauss-Newton step of the PDM. The DRMF update ``[ds/s, drx, dry, drz, dtx, dty,
dq]`` is composed exactly (``s``, ``rz``, ``t`` are a 2-D similarity on top of the rest, see
:mod:`frogcli.models.pdm`). Which views run is chosen from the box: a ridge regressor from the
pooled HOG of the canvas estimates the face's yaw, and the ``views.keep`` views whose centres
are nearest it are fitted (with ``views.select_after`` N, only one of them goes on after N
iterations: the best-scoring one, or the one whose yaw centre is nearest the yaw the
best-scoring fit estimates, ``views.select``). The fits that reach the end are combined
(``views.combine``): the best-scoring one, or the average of their parameters (the views
share the PDM) weighted by the softmax of score / ``views.temperature``. The 16-parameter
result can be polished by a few RLMS iterations over all modes (``rlms.polish_sigmas_px``),
and the polished points freed from the PDM by linear refinement stages (``refine``, SDM-like:
a ridge map from the HOG descriptors at all the points, read from the same canvas map, and
from the current shape to every point's move; learnt from DRMF fits of the training faces),
then by more such stages in a finer canvas aligned to the refined points. When a ridge
regressor reads a large roll from the upright canvas, the canvas is rotated by it first.

Training follows the paper's Algorithm 1: perturbed initialisations (translation, rotation,
scale at the reference size, applied to the canvas frame as a detector's box error would be,
plus non-rigid noise) of every training image, fitted exactly as at test time; after each
stage, the samples whose RMSE fell below ``cascade.converged_rmse_px`` leave and are replaced
by fresh perturbations of the same images.

The package, one module per concern (each imports only those above it):
:mod:`~frogcli.models.drmf.config` (the settings), :mod:`~frogcli.models.drmf.views` (a
view's model and the update algebra), :mod:`~frogcli.models.drmf.refine` (the refinement
stages), :mod:`~frogcli.models.drmf.artefact` (the file layout),
:mod:`~frogcli.models.drmf.model` (:class:`DRMF` and fitting), then the training:
:mod:`~frogcli.models.drmf.train_cascade` (a view, Algorithm 1),
:mod:`~frogcli.models.drmf.train_refine` (the refinement stages) and
:mod:`~frogcli.models.drmf.train` (:func:`train_drmf`). The learnt face detector stored in
the artefact is :class:`~frogcli.models.face_detector.FaceDetector`.
"""

from frogcli.models.drmf.artefact import DEFAULT_MODEL, FORMAT, FORMAT_VERSION
from frogcli.models.drmf.config import (
    VIEW_NAMES,
    CascadeConfig,
    DetectorConfig,
    DictionaryConfig,
    DRMFConfig,
    ExpertsConfig,
    PDMConfig,
    ReferenceConfig,
    RefineConfig,
    RLMSConfig,
    ViewsConfig,
    geometry_of,
)
from frogcli.models.drmf.model import DRMF, FITTERS, FitResult
from frogcli.models.drmf.refine import Refiner
from frogcli.models.drmf.train import is_validation, split_group, train_drmf
from frogcli.models.drmf.train_cascade import StageCallback
from frogcli.models.drmf.views import (
    ViewModel,
    box_features,
    compose,
    update_target,
    yaw_features,
)

__all__ = [
    "DEFAULT_MODEL", "DRMF", "FITTERS", "FORMAT", "FORMAT_VERSION", "VIEW_NAMES",
    "CascadeConfig", "DRMFConfig", "DetectorConfig", "DictionaryConfig", "ExpertsConfig",
    "FitResult", "PDMConfig", "RLMSConfig", "ReferenceConfig", "RefineConfig", "Refiner",
    "StageCallback", "ViewModel", "ViewsConfig", "box_features", "compose", "geometry_of",
    "is_validation", "split_group", "train_drmf", "update_target", "yaw_features",
]
