"""The floor-position filter of ``frog run``'s tracks: a constant-velocity Kalman filter on
each track's ``(X, Z)`` (m), fed with its detections' stereo or ground-plane positions, giving
the floor velocity (and its covariance: the walking direction's certainty)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frogcli.errors import ConfigError
from frogcli.models.tracker import cv_process_noise, cv_transition, kalman_predict, kalman_update


@dataclass(frozen=True)
class GroundFilterConfig:
    """The floor-position filter of each track (section ``ground_filter`` of ``run.yaml``).

    Attributes
    ----------
    accel_m_s2 : float
        Standard deviation of a person's acceleration on the floor (m/s²).
    stereo_sigma : float
        Standard deviation of a stereo position as a share of its depth (both axes).
    plane_sigma : float
        Standard deviation of a ground-plane position (the feet's row) as a share of depth.
    initial_speed_m_s : float
        Standard deviation of a new track's unknown velocity (m/s).
    """

    accel_m_s2: float = 1.0
    stereo_sigma: float = 0.02
    plane_sigma: float = 0.04
    initial_speed_m_s: float = 1.5

    def __post_init__(self) -> None:
        for name in ("accel_m_s2", "stereo_sigma", "plane_sigma", "initial_speed_m_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"ground_filter.{name} {value}: expected a finite value > 0")


class GroundFilter:
    """Constant-velocity Kalman filters of the tracks' floor positions ``(X, Z)`` (m).

    A track's detection gives a floor position from stereo (its median disparity) or from
    the ground plane at its feet, each with a noise growing with the depth; the filter
    fuses them over time and gives the velocity on the floor (m/s).

    Parameters
    ----------
    config : GroundFilterConfig, optional
    """

    def __init__(self, config: GroundFilterConfig | None = None) -> None:
        self.config = config or GroundFilterConfig()
        self._state: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}

    def update(self, track_id: int, timestamp: float, position: np.ndarray | None,
               stereo: bool) -> tuple[np.ndarray, np.ndarray] | None:
        """Predict the track's filter to ``timestamp`` and take ``position`` (m, or None).

        Returns
        -------
        (position, velocity) : two (2,) float arrays, or None before any measurement.
        """
        cfg = self.config
        state = self._state.get(track_id)
        if state is not None:
            x, P, t = state
            dt = timestamp - t
            if dt > 0:
                x, P = kalman_predict(x, P, cv_transition(dt, 2),
                                      cv_process_noise(dt, np.full(2, cfg.accel_m_s2 ** 2)))
        if position is not None:
            z = np.asarray(position, float)
            sigma = (cfg.stereo_sigma if stereo else cfg.plane_sigma) * max(abs(z[1]), 0.5)
            R = np.eye(2) * sigma ** 2
            if state is None:
                x = np.concatenate([z, np.zeros(2)])
                P = np.diag([sigma ** 2, sigma ** 2, cfg.initial_speed_m_s ** 2,
                             cfg.initial_speed_m_s ** 2])
            else:
                x, P, _, _ = kalman_update(x, P, z, np.eye(2, 4), R)
        elif state is None:
            return None
        self._state[track_id] = (x, P, timestamp)
        return x[:2].copy(), x[2:].copy()

    def velocity_covariance(self, track_id: int) -> np.ndarray | None:
        """``(2, 2)`` covariance (m²/s²) of a track's floor velocity, None if unknown."""
        state = self._state.get(track_id)
        return None if state is None else state[1][2:, 2:].copy()

    def forget(self, live_ids: set[int]) -> None:
        """Drop the filters of tracks that are no longer alive."""
        for track_id in [k for k in self._state if k not in live_ids]:
            del self._state[track_id]
