"""The four experts' orientations and the pdf they make: what every other part reads.

The experts' angles and names, the output record of a batch of windows, the mixture of
wrapped Gaussians on 360 one-degree bins that turns four weights into an orientation pdf, and
angle differences. Degrees throughout (people-facing outputs): 0 = facing the camera, 90 =
facing the image's right edge, 180 = back to the camera. The tracker predicts its pdf with
the same mixture.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

EXPERT_ANGLES_DEG = (0.0, 90.0, 180.0, 270.0)
EXPERT_NAMES = ("front", "right", "back", "left")
N_BINS = 360


@dataclass(frozen=True)
class ExpertsOutput:
    """What the experts say about N windows.

    Attributes
    ----------
    person_probability : (N,) float
    orientation_deg : (N,) float
        Maximum-likelihood orientation (argmax of the pdf), degrees.
    weights : (N, 4) float
        Mixture weights of the front, right, back, left experts (sum 1).
    pdf : (N, 360) float
        Orientation pdf over one-degree bins (bin k = k degrees), each row sums to 1.
    """

    person_probability: np.ndarray
    orientation_deg: np.ndarray
    weights: np.ndarray
    pdf: np.ndarray


def wrapped_gaussian_pdf(weights: np.ndarray, means_deg: Sequence[float] = EXPERT_ANGLES_DEG,
                         sigma_deg: float = 45.0, n_bins: int = N_BINS) -> np.ndarray:
    """Mixture of wrapped Gaussians on ``n_bins`` one-degree bins, rows normalised to sum 1.

    Parameters
    ----------
    weights : (N, K) float
        Non-negative mixture weights.
    means_deg : (K,) float
    sigma_deg : float

    Returns
    -------
    pdf : (N, n_bins) float
    """
    basis = _wrapped_basis(np.asarray(means_deg, float), sigma_deg, n_bins)
    pdf = np.asarray(weights, float) @ basis
    return pdf / np.maximum(pdf.sum(axis=1, keepdims=True), 1e-300)


def _wrapped_basis(means_deg: np.ndarray, sigma_deg: float, n_bins: int) -> np.ndarray:
    """(K, n_bins) wrapped Gaussians (wraps -2..2 turns), each summing to 1 over the bins."""
    theta = np.arange(n_bins) * (360.0 / n_bins)
    d = theta[None, :] - means_deg[:, None]
    g = sum(np.exp(-0.5 * ((d + 360.0 * k) / sigma_deg) ** 2) for k in range(-2, 3))
    return g / g.sum(axis=1, keepdims=True)


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def angular_difference_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Absolute difference of angles in degrees, in [0, 180]."""
    d = np.mod(np.asarray(a, float) - np.asarray(b, float), 360.0)
    return np.minimum(d, 360.0 - d)
