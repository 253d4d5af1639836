"""Body-orientation errors: mean absolute angular error, 4- and 8-class accuracy, confusion."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frogcli.features.orientation import orientation_classes
from frogcli.models.experts import angular_difference_deg


@dataclass(frozen=True)
class OrientationScores:
    """Orientation errors of N crops.

    Attributes
    ----------
    mae_deg : float
        Mean absolute angular error of the predicted angle.
    accuracy4 : float
        4-class accuracy on the crops labelled 0/90/180/270 (predicted class: the nearest of
        the four); diagonal labels are ambiguous between two classes and are left out.
    accuracy8 : float
        8-class accuracy on all crops (nearest 45° step).
    confusion8 : (8, 8) int
        Rows: labelled 45° class, columns: predicted.
    n, n_cardinal : int
    """

    mae_deg: float
    accuracy4: float
    accuracy8: float
    confusion8: np.ndarray
    n: int
    n_cardinal: int

    def to_dict(self) -> dict[str, float | int]:
        """JSON-ready numbers (without the matrix)."""
        return {"mae_deg": self.mae_deg, "accuracy4": self.accuracy4,
                "accuracy8": self.accuracy8, "n": self.n, "n_cardinal": self.n_cardinal}


def orientation_scores(predicted_deg: np.ndarray, true_deg: np.ndarray) -> OrientationScores:
    """Compare predicted with labelled orientations (degrees)."""
    pred = np.mod(np.asarray(predicted_deg, float), 360.0)
    true = np.mod(np.asarray(true_deg, float), 360.0)
    err = angular_difference_deg(pred, true)
    cls8_t, cls8_p = orientation_classes(true, 8), orientation_classes(pred, 8)
    cardinal = np.isclose(np.mod(true, 90.0), 0.0) | np.isclose(np.mod(true, 90.0), 90.0)
    cls4_t, cls4_p = orientation_classes(true, 4), orientation_classes(pred, 4)
    confusion = np.zeros((8, 8), int)
    np.add.at(confusion, (cls8_t, cls8_p), 1)
    acc4 = float(np.mean(cls4_t[cardinal] == cls4_p[cardinal])) if cardinal.any() else float("nan")
    return OrientationScores(float(err.mean()), acc4, float(np.mean(cls8_t == cls8_p)),
                             confusion, len(true), int(cardinal.sum()))
