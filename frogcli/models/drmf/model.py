"""The DRMF model and its fitting: canvases, the three fitters, the views' combination.

:class:`DRMF` is what :func:`~frogcli.models.drmf.train.train_drmf` returns and
:meth:`DRMF.load` reads: its frames (the box's canvas, the aligned canvas), the DRMF
cascade, the RLMS baseline and the mean shape, the choice and combination of views, the
polish and the refinement stages. Training and the artefact layout are in their own modules
(:mod:`~frogcli.models.drmf.train`, :mod:`~frogcli.models.drmf.artefact`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from frogcli.errors import ConfigError, DataError, NotFittedError
from frogcli.features.hog_maps import hog_map
from frogcli.io.artefacts import Artefact, write_artefact
from frogcli.models.drmf.artefact import TRAIN_HINT, drmf_artefact, read_drmf
from frogcli.models.drmf.config import DRMFConfig, geometry_of
from frogcli.models.drmf.refine import Refiner
from frogcli.models.drmf.views import ViewModel, compose, r2, yaw_features
from frogcli.models.face_detector import FaceDetector
from frogcli.models.patch_experts import PatchExperts, PatchGeometry, SampledMap, gather_regions
from frogcli.models.pdm import N_RIGID

FITTERS = ("drmf", "rlms", "mean-shape")


@dataclass(frozen=True)
class FitResult:
    """One fitted face.

    Attributes
    ----------
    points : (68, 2) float64
        0-based (x, y) pixels in the image.
    pose_deg : (3,) float64
        Pitch, yaw, roll in degrees (yaw > 0: the face turns towards the image's right edge;
        roll > 0: clockwise in the image, whose y axis points down).
    score : float
        Sum over the landmarks of the patch experts' probability at the fitted points.
    view : str
        ``"left"``, ``"frontal"`` or ``"right"``: the best-scoring view (whose experts
        scored an average of several views' fits).
    n_iter : int
        Iterations (cascade stages for DRMF).
    """

    points: np.ndarray
    pose_deg: np.ndarray
    score: float
    view: str
    n_iter: int


@dataclass
class _FitState:
    """One view being fitted: its canvas parameters and latest score."""

    view: ViewModel
    p: np.ndarray
    score: float = -np.inf


class DRMF:
    """Multiview DRMF face model (see :mod:`frogcli.models.drmf`).

    Parameters
    ----------
    config : DRMFConfig, optional

    Attributes
    ----------
    pdm_ : PDM
    views_ : list of ViewModel
        In the order left, frontal, right.
    yaw_coef_ : (D,) float64
        Ridge regressor from :func:`yaw_features` of the box's canvas to the face's yaw
        (radians), with ``yaw_intercept_`` (None before training or loading).
    refiner_ : Refiner or None
        The free-landmark refinement of a DRMF fit (None without refinement stages).
    roll_coef_ : (D,) float64
        Ridge regressor from :func:`yaw_features` of the box's canvas to the face's roll
        (radians), with ``roll_intercept_`` (None before training or loading).
    aligned_ : list of Refiner
        One single-stage refiner per refinement stage in the aligned canvas (see
        ``refine.aligned_stages``).
    detector : FaceDetector or None
        Maps OpenCV detections to tight landmark boxes (None when trained without).
    provenance_, metrics_ : dict
    """

    def __init__(self, config: DRMFConfig | None = None) -> None:
        self.config = config or DRMFConfig()
        self.refiner_: Refiner | None = None
        self.aligned_: list[Refiner] = []
        self.detector: FaceDetector | None = None
        self.yaw_coef_: np.ndarray | None = None
        self.yaw_intercept_ = 0.0
        self.roll_coef_: np.ndarray | None = None
        self.roll_intercept_ = 0.0
        self.provenance_: dict[str, Any] = {}
        self.metrics_: dict[str, Any] = {}

    # ---- frames and features
    @property
    def geometry(self) -> PatchGeometry:
        return geometry_of(self.config)

    def _check(self) -> None:
        if not hasattr(self, "views_"):
            raise NotFittedError("DRMF used before fit or load: " + TRAIN_HINT)

    @property
    def aligned_size(self) -> tuple[float, int]:
        """Face size and canvas side (px) of the aligned canvas (``refine.aligned_*``)."""
        r = self.config.refine
        return r.aligned_face_size, r.aligned_canvas

    @property
    def aligned_geometry(self) -> PatchGeometry:
        """The descriptor layout read in the aligned canvas: the experts' descriptor with
        ``refine.aligned_cell`` px cells."""
        cell = self.config.refine.aligned_cell
        return dataclasses.replace(self.geometry, cell=cell, step=cell)

    def _affine(self, p: np.ndarray, flip_width: int | None = None,
                size: tuple[float, int] | None = None) -> np.ndarray:
        """(2, 3) map from canvas pixels to image pixels for parameters ``p``: the reference
        canvas, or the canvas of ``size`` (face size, canvas side)."""
        ref = self.config.reference
        face, side = size or (ref.face_size, ref.canvas)
        c = (side - 1) / 2.0
        A = (p[0] / face) * r2(p[3])
        b = p[4:6] - A @ np.array([c, c])
        M = np.hstack([A, b[:, None]])
        if flip_width is not None:  # the sample lives in the mirrored image
            M = np.array([[-1.0, 0.0, flip_width - 1.0], [0.0, 1.0, 0.0]]) @ np.vstack(
                [M, [0.0, 0.0, 1.0]])
        return M

    def image_points(self, points: np.ndarray, frame: np.ndarray,
                     size: tuple[float, int] | None = None) -> np.ndarray:
        """Canvas points ``(N, 2)`` of ``frame`` (and ``size``, as in :meth:`_affine`) in the
        image (its frame's coordinates)."""
        M = self._affine(frame, size=size)
        return points @ M[:, :2].T + M[:, 2]

    def canvas_points(self, points: np.ndarray, frame: np.ndarray,
                      size: tuple[float, int] | None = None) -> np.ndarray:
        """Inverse of :meth:`image_points`."""
        inverse = cv2.invertAffineTransform(self._affine(frame, size=size))
        return points @ inverse[:, :2].T + inverse[:, 2]

    def _warp(self, gray: np.ndarray, frame: np.ndarray, flip_width: int | None = None,
              size: tuple[float, int] | None = None) -> np.ndarray:
        side = (size or (0.0, self.config.reference.canvas))[1]
        return cv2.warpAffine(gray, self._affine(frame, flip_width, size), (side, side),
                              flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_REPLICATE)

    def aligned_canvas(self, gray: np.ndarray, points: np.ndarray,
                       flip_width: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The aligned canvas of image points ``(68, 2)``: the frame of the similarity that
        places the frontal mean (with ``refine.aligned_mirror``: the symmetric template) on
        them, and the image warped to it (:attr:`aligned_size`)."""
        frame = self.pdm_.similarity_init(points, n_modes=0,
                                          symmetric=self.config.refine.aligned_mirror)
        return frame, self._warp(gray, frame, flip_width, self.aligned_size)

    def aligned_map(self, canvas: np.ndarray) -> np.ndarray:
        """Dense HOG map of an aligned canvas (``refine.aligned_cell`` px cells)."""
        g = self.aligned_geometry
        return hog_map(canvas, cell=g.cell, n_bins=g.n_bins)

    def _hog(self, canvas: np.ndarray) -> np.ndarray:
        g = self.geometry
        return hog_map(canvas, cell=g.cell, n_bins=g.n_bins)

    def features(self, gray: np.ndarray, frame: np.ndarray, flip_width: int | None = None
                 ) -> np.ndarray:
        """Dense HOG of the canvas of ``frame`` (warp + HOG: the "features" stage).

        Parameters
        ----------
        gray : (H, W) uint8
        frame : (>= 6,) float
            Parameters whose ``(s, rz, tx, ty)`` define the canvas: the face of scale ``s``
            appears with the reference face size, upright, its model origin at the centre.
        flip_width : int, optional
            Read the horizontally mirrored image of this width (training on mirrors).

        Returns
        -------
        (canvas, canvas, n_bins) float32
        """
        return self._hog(self._warp(gray, frame, flip_width))

    def to_canvas(self, p: np.ndarray, frame: np.ndarray) -> np.ndarray:
        """Image parameters ``p`` expressed in the canvas of ``frame``."""
        ref = self.config.reference
        c = (ref.canvas - 1) / 2.0
        out = np.array(p, np.float64)
        out[0] = p[0] * ref.face_size / frame[0]
        out[3] = p[3] - frame[3]
        out[4:6] = (ref.face_size / frame[0]) * r2(-frame[3]) @ (p[4:6] - frame[4:6]) + c
        return out

    def from_canvas(self, p: np.ndarray, frame: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_canvas`."""
        ref = self.config.reference
        c = (ref.canvas - 1) / 2.0
        out = np.array(p, np.float64)
        out[0] = p[0] * frame[0] / ref.face_size
        out[3] = p[3] + frame[3]
        out[4:6] = (frame[0] / ref.face_size) * r2(frame[3]) @ (p[4:6] - c) + frame[4:6]
        return out

    def canvas_init(self, yaw: float, n_modes: int) -> np.ndarray:
        """The mean at ``yaw`` placed in a box, in the canvas of the box's frontal frame (the
        same for every square box: the canvas is defined by the box)."""
        face = self.config.reference.face_size
        frame = self.init_params((0.0, 0.0, face, face), 0.0, 0)
        return self.to_canvas(self.init_params((0.0, 0.0, face, face), yaw, n_modes), frame)

    def box_init(self, yaw: float, n_modes: int) -> np.ndarray:
        """``init_coef`` (2, 6 + n_modes) of ``views.init = "box"``: :meth:`canvas_init`,
        whatever the box's aspect ratio."""
        return np.vstack([self.canvas_init(yaw, n_modes), np.zeros(N_RIGID + n_modes)])

    # ---- initialisation
    def init_params(self, box: Sequence[float], yaw: float, n_modes: int) -> np.ndarray:
        """The mean shape at ``yaw`` (radians) placed in a tight landmark box (x, y, w, h)."""
        base = np.zeros(N_RIGID + n_modes)
        base[0], base[2] = 1.0, yaw
        pts = self.pdm_.project(base)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        x, y, w, h = (float(v) for v in box)
        scale = 0.5 * (w / (hi[0] - lo[0]) + h / (hi[1] - lo[1]))
        base[0] = scale
        base[4:6] = np.array([x + w / 2.0, y + h / 2.0]) - scale * (lo + hi) / 2.0
        return base

    # ---- fitting
    def fit(self, image: np.ndarray, box: Sequence[float], fitter: str = "drmf") -> FitResult:
        """Fit the 68 landmarks of the face in ``box``.

        The image is warped once to the canvas of the box (the frontal mean in the box
        appears at the reference size; rotated by the estimated roll if it is large, see
        :meth:`box_canvas`); every view and iteration reads that HOG map.

        Parameters
        ----------
        image : (H, W) or (H, W, 3) uint8
            Gray or BGR image.
        box : (x, y, w, h) float
            Tight bounding box of the 68 landmarks, pixels.
        fitter : {"drmf", "rlms", "mean-shape"}
            ``"mean-shape"``: the frontal view's initial shape in the box, no iterations
            (``views.init``: its mean training shape by the learnt box map, or the PDM mean
            placed in the box).

        Returns
        -------
        FitResult
            The fits of the views kept for the box (:meth:`kept_views`) combined at the end
            (:meth:`combine`; ``view`` is the best-scoring one), or the view chosen after
            ``views.select_after`` iterations (:meth:`select_view`), polished and (DRMF
            only) refined (:meth:`refine`, then :meth:`refine_aligned`; the pose and score
            are the PDM fit's);
            ``"mean-shape"``: the frontal view.
        """
        self._check()
        if fitter not in FITTERS:
            raise ConfigError(f"fitter {fitter!r}: choose one of {', '.join(FITTERS)}")
        box = np.asarray(box, np.float64).ravel()
        if box.shape != (4,) or not np.isfinite(box).all() or box[2] <= 1 or box[3] <= 1:
            raise DataError(f"face box {box.tolist()}: expected (x, y, w, h) with w, h > 1")
        gray = _gray(image)
        frame, fmap = self.box_canvas(gray, box, upright=fitter == "mean-shape")
        p, points, score, view, n_iter = self.fit_canvas(fmap, box, fitter)
        result = self._result(p, points, frame, score, view, n_iter)
        if fitter != "drmf" or not self.aligned_:
            return result
        return dataclasses.replace(result, points=self.refine_aligned(gray, result.points),
                                   n_iter=n_iter + len(self.aligned_))

    def box_canvas(self, gray: np.ndarray, box: Sequence[float], flip_width: int | None = None,
                   upright: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The canvas a box is fitted in: its frame and HOG map (the "features" stage).

        The frontal mean placed in the box appears at the reference size; if the roll that
        :meth:`estimate_roll` reads from that canvas exceeds ``views.roll_min_deg`` (and not
        ``upright``), the canvas is rotated by it about the box centre and computed again.
        ``flip_width``: the box is in the mirrored image (as in :meth:`features`).
        """
        box = np.asarray(box, np.float64)
        frame = self.init_params(box, 0.0, 0)
        fmap = self.features(gray, frame, flip_width)
        roll = 0.0 if upright else self.estimate_roll(fmap)
        if not abs(roll) > np.radians(self.config.views.roll_min_deg):
            return frame, fmap
        centre = box[:2] + box[2:] / 2.0
        frame[3] = roll
        frame[4:6] = centre + r2(roll) @ (frame[4:6] - centre)
        return frame, self.features(gray, frame, flip_width)

    def fit_canvas(self, fmap: np.ndarray, box: np.ndarray, fitter: str = "drmf"
                   ) -> tuple[np.ndarray, np.ndarray | None, float, str, int]:
        """:meth:`fit` in the canvas of ``box`` whose HOG map is ``fmap``.

        Returns
        -------
        p : (6 + k,) float64
            Canvas parameters.
        points : (68, 2) float64 or None
            Canvas points moved by the refinement stages (None without them: the
            projection of ``p``).
        score : float
        view : str
        n_iter : int
        """
        if fitter == "mean-shape":
            view = self.views_[len(self.views_) // 2]
            p = view.initial(box, view.stage_bias.shape[1])
            regions = gather_regions(fmap, self.pdm_.project(p), self.geometry)
            score = float(view.experts.centre_response(regions).sum())
            return p, None, score, view.name, 0
        views = self.kept_views(fmap)
        maps = SampledMap(fmap)
        if fitter == "drmf":
            states = [_FitState(v, v.initial(box, v.stage_bias.shape[1])) for v in views]
            n_iter = len(views[0].stage_weights)
            step = self._drmf_step
        else:
            states = [_FitState(v, v.initial(box, N_RIGID + self.pdm_.n_modes))
                      for v in views]
            n_iter = len(self.config.rlms.sigmas_px)
            step = self._rlms_iteration
        select = self.config.views.select_after
        for it in range(n_iter):
            for state in states:
                step(maps, state, it)
            if it + 1 == select and len(states) > 1:
                states = [self.select_view(states)]
        best = self.combine(states)
        if fitter == "drmf":
            n_iter += self.polish(maps, best)
        if not np.isfinite(best.score):  # an average that no polish has scored
            responses, pts, _ = self._maps(maps, best, best.view.experts)
            best.score = self._score_at(responses, pts, pts, best.view.experts.geometry)
        points = None
        if fitter == "drmf" and self.refiner_ is not None:
            points = self.refine(fmap, self.pdm_.project(best.p))
            n_iter += len(self.refiner_.weights)
        return best.p, points, best.score, best.view.name, n_iter

    def refine(self, fmap: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Canvas points ``(68, 2)`` moved by every refinement stage (``refiner_``)."""
        assert self.refiner_ is not None
        for stage in range(len(self.refiner_.weights)):
            points = self.refiner_.step(fmap, points, self.geometry, stage)
        return points

    def refine_aligned(self, gray: np.ndarray, points: np.ndarray,
                       flip_width: int | None = None) -> np.ndarray:
        """Image points ``(68, 2)`` moved by every stage in their aligned canvas
        (``aligned_``; ``flip_width``: of the mirrored image, as in :meth:`features`)."""
        if not self.aligned_:
            return points
        frame, canvas = self.aligned_canvas(gray, points, flip_width)
        fmap, size = self.aligned_map(canvas), self.aligned_size
        moved = self.canvas_points(points, frame, size)
        mirror = size[1] if self.config.refine.aligned_mirror else None
        for refiner in self.aligned_:
            moved = refiner.step(fmap, moved, self.aligned_geometry, 0, mirror)
        return self.image_points(moved, frame, size)

    def estimate_yaw(self, fmap: np.ndarray) -> float:
        """The face's yaw (radians) estimated from the HOG map of its box's canvas (see
        ``yaw_coef_``)."""
        return self._regressed_angle(fmap, self.yaw_coef_, self.yaw_intercept_)

    def estimate_roll(self, fmap: np.ndarray) -> float:
        """The face's roll (radians, the PDM's ``rz``) estimated from the HOG map of its
        box's canvas (see ``roll_coef_``)."""
        return self._regressed_angle(fmap, self.roll_coef_, self.roll_intercept_)

    def _regressed_angle(self, fmap: np.ndarray, coef: np.ndarray | None,
                         intercept: float) -> float:
        if coef is None:
            raise NotFittedError("DRMF used before fit or load: " + TRAIN_HINT)
        x = yaw_features(fmap, self.config.views.yaw_pool_px)
        return float(x @ coef + intercept)

    def kept_views(self, fmap: np.ndarray) -> list[ViewModel]:
        """The views fitted to the face of this canvas HOG map: the ``views.keep`` whose
        centres are nearest :meth:`estimate_yaw`, in model order (all of them with keep 0 or
        at least as many as views); only the nearest if it is within
        ``views.single_within_deg``."""
        keep = self.config.views.keep
        if not keep or keep >= len(self.views_):
            return list(self.views_)
        yaw = self.estimate_yaw(fmap)
        distance = np.array([abs(v.yaw - yaw) for v in self.views_])
        order = np.argsort(distance, kind="stable")
        if distance[order[0]] < np.radians(self.config.views.single_within_deg):
            keep = 1
        return [self.views_[i] for i in sorted(order[:keep])]

    def combine(self, states: list[_FitState]) -> _FitState:
        """What the fits that reached the end give (``views.combine``): the best-scoring one,
        or a new state whose parameters are theirs weighted by softmax(score / temperature),
        on the best one's view (the views share the PDM), not scored yet (score -inf)."""
        best = max(states, key=lambda s: s.score)
        if self.config.views.combine == "best" or len(states) == 1:
            return best
        scores = np.array([s.score for s in states])
        w = np.exp((scores - scores.max()) / self.config.views.temperature)
        p = np.tensordot(w / w.sum(), np.stack([s.p for s in states]), axes=1)
        return _FitState(best.view, p)

    def polish(self, maps: SampledMap, state: _FitState) -> int:
        """Polish a DRMF fit in place by ``rlms.polish_sigmas_px`` RLMS iterations over all
        modes (on the fine stages' maps if the view has them); returns their number."""
        rlms = self.config.rlms
        if rlms.polish_sigmas_px:
            state.p = np.concatenate([state.p, np.zeros(N_RIGID + self.pdm_.n_modes
                                                        - len(state.p))])
            experts = state.view.fine_experts or state.view.experts
            for sigma in rlms.polish_sigmas_px:
                self._rlms_step(maps, state, sigma, rlms.polish_reg, experts)
        return len(rlms.polish_sigmas_px)

    def select_view(self, states: list[_FitState]) -> _FitState:
        """The view fit that goes on after ``views.select_after`` iterations: the best-scoring
        one, or (``views.select = "yaw"``) the one whose view centre is nearest the yaw the
        best-scoring fit estimates."""
        best = max(states, key=lambda s: s.score)
        if self.config.views.select == "score":
            return best
        return min(states, key=lambda s: abs(s.view.yaw - best.p[2]))

    def _result(self, p_canvas: np.ndarray, points: np.ndarray | None, frame: np.ndarray,
                score: float, view: str, n_iter: int) -> FitResult:
        p = self.from_canvas(p_canvas, frame)
        points = self.pdm_.project(p) if points is None else self.image_points(points, frame)
        return FitResult(points=points, pose_deg=np.degrees(p[1:4]),
                         score=score, view=view, n_iter=n_iter)

    def _maps(self, maps: SampledMap, state: _FitState, experts: PatchExperts
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pts = self.pdm_.project(state.p)
        regions = maps.regions(pts, experts.geometry)
        return experts.responses(regions), pts, regions

    def _drmf_step(self, maps: SampledMap, state: _FitState, it: int) -> None:
        experts = state.view.experts_at(it)
        responses, pts, regions = self._maps(maps, state, experts)
        delta = state.view.update(responses, regions, it)
        state.p = compose(state.p, delta, self.config.reference.face_size)
        state.score = self._score_at(responses, pts, self.pdm_.project(state.p),
                                     experts.geometry)

    def _rlms_iteration(self, maps: SampledMap, state: _FitState, it: int) -> None:
        rlms = self.config.rlms
        self._rlms_step(maps, state, rlms.sigmas_px[it], rlms.reg, state.view.experts)

    def _rlms_step(self, maps: SampledMap, state: _FitState, sigma: float, reg: float,
                   experts: PatchExperts) -> None:
        responses, pts, _ = self._maps(maps, state, experts)
        grid = np.rint(pts)[:, None, :] + experts.geometry.offsets()[None]    # (L, W*W, 2)
        d2 = np.square(grid - pts[:, None, :]).sum(axis=2)
        w = responses.reshape(len(pts), -1) * np.exp(-d2 / (2.0 * sigma ** 2))
        target = (w[:, :, None] * grid).sum(axis=1) / np.maximum(w.sum(axis=1), 1e-12)[:, None]
        prior = np.concatenate([np.zeros(N_RIGID), reg / self.pdm_.eigenvalues])
        J = self.pdm_.jacobian(state.p)
        H = J.T @ J + np.diag(prior) + 1e-6 * np.eye(len(state.p))
        state.p = state.p + np.linalg.solve(H, J.T @ (target - pts).ravel() - prior * state.p)
        state.score = self._score_at(responses, pts, self.pdm_.project(state.p),
                                     experts.geometry)

    def _score_at(self, responses: np.ndarray, map_pts: np.ndarray, pts: np.ndarray,
                  g: PatchGeometry) -> float:
        """Sum of the responses at ``pts``, read bilinearly from the maps (of geometry ``g``)
        computed around ``map_pts`` (no extra feature pass); points off the maps read their
        border."""
        pos = np.clip((pts - np.rint(map_pts)) / g.step + g.window // 2, 0, g.window - 1)
        x0 = np.minimum(np.floor(pos).astype(int), g.window - 2)
        f = pos - x0
        lm = np.arange(len(pts))
        r = responses
        val = (r[lm, x0[:, 1], x0[:, 0]] * (1 - f[:, 0]) * (1 - f[:, 1])
               + r[lm, x0[:, 1], x0[:, 0] + 1] * f[:, 0] * (1 - f[:, 1])
               + r[lm, x0[:, 1] + 1, x0[:, 0]] * (1 - f[:, 0]) * f[:, 1]
               + r[lm, x0[:, 1] + 1, x0[:, 0] + 1] * f[:, 0] * f[:, 1])
        return float(val.sum())

    # ---- persistence
    def to_artefact(self) -> Artefact:
        """The model as a ``"drmf"`` artefact (see :mod:`frogcli.models.drmf.artefact`)."""
        self._check()
        return drmf_artefact(self)

    def save(self, path: str | Path, force: bool = False) -> None:
        """Write the model as an HDF5 artefact (atomic; ``force`` to overwrite)."""
        write_artefact(Path(path), self.to_artefact(), force)

    @classmethod
    def load(cls, path: str | Path) -> DRMF:
        """Read a model written by :meth:`save`; ``"default"`` is the shipped model.

        Raises
        ------
        ArtefactError
            Missing file, another format, another version, or missing arrays.
        """
        return read_drmf(path, cls)


def _gray(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    if img.ndim != 2:
        raise DataError(f"image of shape {img.shape}: expected (H, W) or (H, W, 3)")
    if img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    return img

