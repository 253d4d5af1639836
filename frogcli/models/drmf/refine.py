"""DRMF's free-landmark refinement stages at fitting time: what a stage learnt and its move.

A :class:`Refiner` frees the points of a PDM fit: each stage moves every point by a linear
map of the HOG descriptors at all the points and of the current shape (SDM-like). The same
class serves the stages in the box's canvas and those in the aligned canvas; how they are
learnt is in :mod:`frogcli.models.drmf.train_refine`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frogcli.models.patch_experts import PatchGeometry, mirrored_descriptors, point_descriptors
from frogcli.models.pdm import mirror_points


@dataclass
class Refiner:
    """What the refinement stages learnt, in canvas pixels (see
    :class:`~frogcli.models.drmf.config.RefineConfig`).

    Attributes
    ----------
    mean : (L, dim) float32
        Mean descriptor per landmark.
    components : (L, K, dim) float32
        Per-landmark PCA rows divided by their sd (whitened projections).
    shape_mean : (2L,) float64
        Mean canvas shape ``(x0, y0, x1, ...)`` of the training fits.
    shape_scale : float
        Divisor of the centred shape (its sd / ``shape_weight``).
    weights : (S, L*K + 2L, 2L) float64
        Per stage: from the inputs (:meth:`inputs`) to the points' moves.
    bias : (S, 2L) float64
    """

    mean: np.ndarray
    components: np.ndarray
    shape_mean: np.ndarray
    shape_scale: float
    weights: np.ndarray
    bias: np.ndarray

    def inputs(self, descriptors: np.ndarray, points: np.ndarray) -> np.ndarray:
        """The regression inputs of descriptors ``(..., L, dim)`` at points ``(..., L, 2)``:
        ``(..., L*K + 2L)`` (the whitened projections, then the scaled centred shape)."""
        app = np.einsum("...ld,lkd->...lk", descriptors - self.mean, self.components)
        flat = points.reshape(*points.shape[:-2], -1)
        return np.concatenate([app.reshape(*app.shape[:-2], -1),
                               (flat - self.shape_mean) / self.shape_scale], axis=-1)

    def step(self, fmap: np.ndarray, points: np.ndarray, geometry: PatchGeometry,
             stage: int, mirror_width: int | None = None) -> np.ndarray:
        """The points ``(L, 2)`` moved by ``stage``, reading the canvas HOG map ``fmap``.
        ``mirror_width``: the canvas's width; the move is the mean of this one and the
        move read in the mirrored canvas at the mirrored points, mirrored back."""
        descriptors = point_descriptors(fmap, points, geometry)
        if mirror_width is not None:  # both readings in one batch
            flipped = mirror_points(points, mirror_width)
            descriptors = np.stack([descriptors,
                                    mirrored_descriptors(fmap, flipped, geometry)])
            points = np.stack([points, flipped])
        x = self.inputs(descriptors, points)
        moved = points + (x @ self.weights[stage] + self.bias[stage]).reshape(points.shape)
        if mirror_width is None:
            return moved
        return 0.5 * (moved[0] + mirror_points(moved[1], mirror_width))

    def to_arrays(self, prefix: str) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """The artefact arrays (keys under ``prefix``) and their units."""
        arrays = {prefix + "mean": self.mean, prefix + "components": self.components,
                  prefix + "shape_mean": self.shape_mean,
                  prefix + "shape_scale": np.array(self.shape_scale),
                  prefix + "weights": self.weights, prefix + "bias": self.bias}
        units = {prefix + "shape_mean": "canvas px", prefix + "shape_scale": "canvas px",
                 prefix + "weights": "canvas px per input", prefix + "bias": "canvas px"}
        return arrays, units

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str, n_points: int, dim: int,
                    n_stages: int) -> Refiner:
        """Read :meth:`to_arrays`; ValueError (KeyError if missing) unless the arrays match
        ``n_points`` landmarks, descriptors of ``dim`` and ``n_stages`` stages."""
        r = cls(mean=np.asarray(arrays[prefix + "mean"], np.float32),
                components=np.asarray(arrays[prefix + "components"], np.float32),
                shape_mean=np.asarray(arrays[prefix + "shape_mean"], np.float64),
                shape_scale=float(arrays[prefix + "shape_scale"]),
                weights=np.asarray(arrays[prefix + "weights"], np.float64),
                bias=np.asarray(arrays[prefix + "bias"], np.float64))
        n_in = r.components.shape[0] * r.components.shape[1] + 2 * n_points
        if (r.mean.shape != (n_points, dim) or r.components.shape[0] != n_points
                or r.weights.shape != (n_stages, n_in, 2 * n_points)
                or r.bias.shape != (n_stages, 2 * n_points)):
            raise ValueError(f"the {prefix.rstrip('/')} arrays do not match the landmarks, "
                             "the descriptor and the refine stages")
        return r

