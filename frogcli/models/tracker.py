"""Multi-person tracker of ``frog run``: constant-velocity Kalman filters in the image.

After the tracking stage of Enzweiler/Gavrila-style pedestrian systems: each track is a
Kalman filter on ``(x, y, s)`` — box centre x, foot row (the box bottom) and box height, all
in pixels — with a constant-velocity state ``[x, y, s, vx, vy, vs]`` (px, px/s). Per frame:

1. :meth:`Tracker.predict` moves every track ``dt`` seconds ahead (frames may be skipped);
   the white-acceleration process noise scales with the track's height, as a near person
   moves more pixels than a far one for the same acceleration in metres.
2. :meth:`Tracker.update` gates every (track, detection) pair by the squared Mahalanobis
   distance of the innovation (the chi-square quantile at ``gate_probability``, 3 dof) and
   assigns globally (Hungarian) on the Gaussian's negative log-likelihood
   ``d² + ln det S``; matched tracks take their detection, the others coast; the existence
   probability is a low-pass of the detections' ``P(person)``; tracks are confirmed once it
   exceeds ``confirm`` and deleted when a miss takes it below ``delete``; unmatched
   detections with ``P(person) >= birth_probability`` start new tracks.

Each track also smooths the four orientation mixture weights (front, right, back, left) of
its detections with a random-walk Kalman filter and carries the 360-bin orientation pdf made
from them (:func:`frogcli.models.experts.wrapped_gaussian_pdf`).

The Kalman pieces are plain functions (:func:`cv_transition`, :func:`cv_process_noise`,
:func:`kalman_predict`, :func:`kalman_update`, :func:`mahalanobis2`, :func:`assign`) so they
can be checked on their own. Everything is deterministic.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from frogcli.errors import ConfigError, DataError
from frogcli.geometry.boxes import box_intersections
from frogcli.models.experts import EXPERT_ANGLES_DEG, N_BINS, wrapped_gaussian_pdf

#: Measured quantities ``(x, y, s)``: centre x, foot row, height (px).
N_AXES = 3
#: ``H``: the measurement takes the positions of the state ``[x, y, s, vx, vy, vs]``.
MEASUREMENT_MATRIX = np.hstack([np.eye(N_AXES), np.zeros((N_AXES, N_AXES))])
#: Heights below this (px) are treated as this in noise models and output boxes, so a track
#: coasting over a long gap with a shrinking scale never gets a zero or negative variance.
_MIN_HEIGHT_PX = 1.0


@dataclass(frozen=True)
class TrackerConfig:
    """Configuration of the tracker (section ``tracker`` of ``configs/run.yaml``).

    Attributes
    ----------
    gate_probability : float
        Probability mass of the innovation's chi-square gate (3 dof); pairs beyond the
        quantile are never assigned. 0.99 -> d² <= 11.34.
    existence_gain : float
        ``g`` of the existence low-pass ``p <- (1 - g) p + g P(person)`` (matched); a new
        track starts at ``g P(person)``, from p = 0.
    birth_gain : float or None
        A new track starts at ``birth_gain P(person)`` instead (None: ``existence_gain``):
        above ``confirm / P`` a confident detection is confirmed in its first frame.
    miss_gain : float or None
        ``g`` of a miss, ``p <- (1 - g) p`` (None: ``existence_gain``). Smaller keeps a
        track through a longer occlusion (0.15: about 1 s at 10 Hz from p = 0.95).
    occluded_miss_gain : float or None
        ``g`` of a miss of a confirmed track whose predicted box is hidden, at least
        ``occluded_share`` of it, behind nearer tracks' boxes (a nearer box's foot row is
        lower in the image): a person walking behind another is not expected to be seen,
        so the track coasts longer (0.05: about 3 s at 10 Hz). None: as any miss.
    occluded_share : float
        Share of a track's box covered by nearer tracks that makes a miss an occlusion.
    report_misses : int or None
        ``frog run`` reports a confirmed track while it has missed at most this many frames
        in a row (None: while it lives); beyond, its predicted box is more often off its
        person than on, and the track lives on unreported to take its person back.
    confirm : float
        A track is confirmed (and stays so) once its existence probability exceeds this.
    delete : float
        A track is deleted when a miss takes its existence probability below this.
    birth_probability : float
        An unmatched detection starts a track when its ``P(person)`` is at least this.
    accel_m_s2 : float
        Standard deviation of a person's acceleration (m/s²) in the white-acceleration
        model of x and y; in pixels it is ``accel_m_s2 * s / assumed_person_height_m``.
    scale_accel : float
        Standard deviation of the height's acceleration as a fraction of the height (1/s²):
        the scale axis' acceleration is ``scale_accel * s`` px/s².
    assumed_person_height_m : float
        Height (m) that converts metres to pixels at a track's height ``s``.
    sigma_xy : float
        Standard deviation of the measured centre x and foot row as a fraction of the
        measured box height (px per px).
    sigma_s : float
        Standard deviation of the measured box height as a fraction of itself.
    initial_speed_m_s : float
        Standard deviation (m/s) of a new track's unknown x and y velocity, converted to
        px/s by ``s / assumed_person_height_m``; the velocity starts at 0.
    initial_scale_rate : float
        Standard deviation of a new track's height rate as a fraction of its height (1/s).
    aspect_gain : float
        Gain of the low-pass of the track's box aspect ``w / h`` (the filter has no width).
    orientation_process_var : float
        Variance per second of the random walk of each orientation weight (1/s).
    orientation_measurement_var : float
        Variance of each measured orientation weight (unitless).
    sigma_deg : float
        Standard deviation (degrees) of the wrapped Gaussians of the orientation pdf.
    """

    gate_probability: float = 0.99
    existence_gain: float = 0.3
    birth_gain: float | None = None
    miss_gain: float | None = None
    occluded_miss_gain: float | None = 0.05
    occluded_share: float = 0.5
    report_misses: int | None = None
    confirm: float = 0.4
    delete: float = 0.2
    birth_probability: float = 0.5
    accel_m_s2: float = 1.5
    scale_accel: float = 0.3
    assumed_person_height_m: float = 1.7
    sigma_xy: float = 0.05
    sigma_s: float = 0.07
    initial_speed_m_s: float = 1.5
    initial_scale_rate: float = 0.5
    aspect_gain: float = 0.2
    orientation_process_var: float = 0.05
    orientation_measurement_var: float = 0.04
    sigma_deg: float = 45.0

    def __post_init__(self) -> None:
        if not 0.0 < self.gate_probability < 1.0:
            raise ConfigError(f"tracker.gate_probability {self.gate_probability}: expected "
                              "0 < p < 1, e.g. 0.99")
        if self.miss_gain is not None and not 0.0 < self.miss_gain <= 1.0:
            raise ConfigError(f"tracker.miss_gain {self.miss_gain}: expected 0 < g <= 1")
        if self.birth_gain is not None and not 0.0 < self.birth_gain <= 1.0:
            raise ConfigError(f"tracker.birth_gain {self.birth_gain}: expected 0 < g <= 1")
        if self.occluded_miss_gain is not None and not 0.0 < self.occluded_miss_gain <= 1.0:
            raise ConfigError(f"tracker.occluded_miss_gain {self.occluded_miss_gain}: "
                              "expected 0 < g <= 1")
        if self.report_misses is not None and self.report_misses < 0:
            raise ConfigError(f"tracker.report_misses {self.report_misses}: expected >= 0")
        if not 0.0 < self.occluded_share <= 1.0:
            raise ConfigError(f"tracker.occluded_share {self.occluded_share}: expected 0..1")
        for name in ("existence_gain", "aspect_gain"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ConfigError(f"tracker.{name} {getattr(self, name)}: expected 0 < g <= 1")
        if not 0.0 <= self.delete < self.confirm <= 1.0:
            raise ConfigError(f"tracker.delete {self.delete}, tracker.confirm {self.confirm}: "
                              "expected 0 <= delete < confirm <= 1")
        if not 0.0 <= self.birth_probability <= 1.0:
            raise ConfigError(f"tracker.birth_probability {self.birth_probability}: "
                              "expected 0..1")
        for name in ("accel_m_s2", "scale_accel", "assumed_person_height_m", "sigma_xy",
                     "sigma_s", "initial_speed_m_s", "initial_scale_rate",
                     "orientation_process_var", "orientation_measurement_var", "sigma_deg"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"tracker.{name} {value}: expected a finite value > 0")

    @property
    def gate(self) -> float:
        """The gate on the squared Mahalanobis distance (chi-square quantile, 3 dof)."""
        return float(chi2.ppf(self.gate_probability, N_AXES))


@dataclass(frozen=True)
class Measurement:
    """One detection of this frame.

    Attributes
    ----------
    box : (4,) float
        ``[x, y, w, h]`` px, the person's extent feet to head (``x, y`` the top-left corner).
    probability : float
        ``P(person)`` of the detection, in [0, 1].
    weights : (4,) float or None
        Orientation mixture weights (front, right, back, left), non-negative, summing to 1;
        None when orientation was not computed this frame.

    Raises
    ------
    DataError
        A box that is not 4 finite numbers with ``w, h > 0``, a probability outside [0, 1],
        or weights that are not 4 non-negative numbers summing to 1.
    """

    box: np.ndarray
    probability: float
    weights: np.ndarray | None = None

    def __post_init__(self) -> None:
        box = np.asarray(self.box, dtype=float)
        if box.shape != (4,) or not np.all(np.isfinite(box)) or box[2] <= 0 or box[3] <= 0:
            raise DataError(f"detection box {np.asarray(self.box).tolist()}: expected "
                            "[x, y, w, h] with finite numbers and w, h > 0 px")
        p = float(self.probability)
        if not 0.0 <= p <= 1.0:
            raise DataError(f"detection probability {self.probability}: expected 0..1")
        object.__setattr__(self, "box", box)
        object.__setattr__(self, "probability", p)
        if self.weights is not None:
            w = np.asarray(self.weights, dtype=float)
            if (w.shape != (len(EXPERT_ANGLES_DEG),) or not np.all(np.isfinite(w))
                    or np.any(w < 0) or abs(w.sum() - 1.0) > 1e-3):
                raise DataError(f"detection weights {np.asarray(self.weights).tolist()}: "
                                "expected 4 non-negative numbers summing to 1, or None")
            object.__setattr__(self, "weights", w / w.sum())

    @property
    def z(self) -> np.ndarray:
        """(3,) float: the measured ``(x, y, s)`` = (centre x, foot row, height) in px."""
        x, y, w, h = self.box
        return np.array([x + w / 2.0, y + h, h])


@dataclass(frozen=True)
class TrackState:
    """A track after this frame (arrays are read-only copies).

    Attributes
    ----------
    id : int
        Unique id, from 1, never reused.
    box : (4,) float
        Filtered ``[x, y, w, h]`` px; ``h`` the filtered height, ``w = h`` times the track's
        smoothed aspect ``w / h``, bottom centre at the filtered (centre x, foot row).
    velocity : (3,) float
        Filtered velocity of ``(x, y, s)`` in px/s.
    covariance : (6, 6) float
        Covariance of the state ``[x, y, s, vx, vy, vs]`` (px², px²/s, px²/s²).
    probability : float
        Existence probability (the low-pass of the detections' ``P(person)``).
    weights : (4,) float
        Smoothed orientation mixture weights (front, right, back, left), summing to 1;
        uniform while the track's detections never had weights.
    pdf : (360,) float
        Orientation pdf, bin ``k`` = ``k`` degrees, summing to 1.
    orientation_deg : float
        The pdf's argmax (degrees).
    age : int
        Frames (updates) since birth, 0 at birth.
    hits : int
        Frames with a matched detection, the birth included.
    misses : int
        Consecutive frames without a detection.
    confirmed : bool
        Whether the existence probability ever exceeded ``confirm``.
    detection : int or None
        Index of this frame's matched measurement (the birth detection in the birth frame).
    """

    id: int
    box: np.ndarray
    velocity: np.ndarray
    covariance: np.ndarray
    probability: float
    weights: np.ndarray
    pdf: np.ndarray
    orientation_deg: float
    age: int
    hits: int
    misses: int
    confirmed: bool
    detection: int | None


def cv_transition(dt: float, n_axes: int = N_AXES) -> np.ndarray:
    """Constant-velocity transition matrix ``F`` for the state ``[p_1..p_n, v_1..v_n]``.

    Parameters
    ----------
    dt : float
        Time step (s).
    n_axes : int
        Number of position axes ``n``.

    Returns
    -------
    F : (2n, 2n) float
        ``[[I, dt I], [0, I]]``.
    """
    eye = np.eye(n_axes)
    return np.block([[eye, dt * eye], [np.zeros((n_axes, n_axes)), eye]])


def cv_process_noise(dt: float, q: float | np.ndarray) -> np.ndarray:
    """Discretised white-acceleration process noise ``Q = G G^T q`` per axis.

    The acceleration is constant over the step with variance ``q``; ``G = [dt²/2; dt]``
    maps it to (position, velocity), so per axis ``Q = q [[dt⁴/4, dt³/2], [dt³/2, dt²]]``.

    Parameters
    ----------
    dt : float
        Time step (s).
    q : float or (n,) float
        Acceleration variance of each axis ((unit/s²)²).

    Returns
    -------
    Q : (2n, 2n) float
        For the state ``[p_1..p_n, v_1..v_n]``.
    """
    q = np.atleast_1d(np.asarray(q, dtype=float))
    qd = np.diag(q)
    return np.block([[qd * dt**4 / 4.0, qd * dt**3 / 2.0],
                     [qd * dt**3 / 2.0, qd * dt**2]])


def kalman_predict(x: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Kalman prediction ``x' = F x``, ``P' = F P F^T + Q``.

    Parameters
    ----------
    x : (n,) float
    P, F, Q : (n, n) float

    Returns
    -------
    x, P : (n,) and (n, n) float
        The predicted state and covariance (symmetrised).
    """
    x = F @ x
    P = F @ P @ F.T + Q
    return x, 0.5 * (P + P.T)


def kalman_update(x: np.ndarray, P: np.ndarray, z: np.ndarray, H: np.ndarray,
                  R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Kalman measurement update, covariance in Joseph form.

    The Joseph form ``(I - K H) P (I - K H)^T + K R K^T`` stays symmetric positive definite
    under rounding, where ``(I - K H) P`` can lose definiteness.

    Parameters
    ----------
    x : (n,) float
    P : (n, n) float
    z : (m,) float
        Measurement.
    H : (m, n) float
    R : (m, m) float
        Measurement covariance.

    Returns
    -------
    x, P : (n,) and (n, n) float
        The updated state and covariance.
    innovation : (m,) float
        ``z - H x`` before the update.
    S : (m, m) float
        Innovation covariance ``H P H^T + R``.
    """
    innovation = z - H @ x
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T  # P H^T S^-1, with S and P symmetric
    A = np.eye(len(x)) - K @ H
    P = A @ P @ A.T + K @ R @ K.T
    return x + K @ innovation, 0.5 * (P + P.T), innovation, S


def mahalanobis2(innovation: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Squared Mahalanobis distance ``ν^T S^-1 ν``, batched over leading axes.

    Parameters
    ----------
    innovation : (..., m) float
    S : (..., m, m) float
        Innovation covariances.

    Returns
    -------
    d2 : (...) float
    """
    nu = np.asarray(innovation, dtype=float)
    solved = np.linalg.solve(S, nu[..., None])[..., 0]
    return np.einsum("...i,...i->...", nu, solved)


def assign(cost: np.ndarray, feasible: np.ndarray) -> list[tuple[int, int]]:
    """Minimum-cost assignment of rows to columns among the feasible pairs (Hungarian).

    Infeasible pairs get a cost larger than any sum of feasible costs, so the assignment
    first maximises the number of feasible pairs, then minimises their total cost; the
    infeasible pairs it must still make are dropped.

    Parameters
    ----------
    cost : (T, M) float
        Cost of each (row, column) pair; only feasible entries are read.
    feasible : (T, M) bool

    Returns
    -------
    pairs : list of (int, int)
        ``(row, column)`` pairs, sorted by row.
    """
    if not np.any(feasible):
        return []
    c = np.where(feasible, cost, 0.0)
    c = c - c[feasible].min()
    big = min(c.shape) * c[feasible].max() + 1.0
    rows, cols = linear_sum_assignment(np.where(feasible, c, big))
    return [(int(r), int(k)) for r, k in zip(rows, cols, strict=True) if feasible[r, k]]


def measurement_noise(heights: np.ndarray, config: TrackerConfig) -> np.ndarray:
    """Measurement covariances ``R = diag((σ_xy h)², (σ_xy h)², (σ_s h)²)``.

    Parameters
    ----------
    heights : (M,) float
        Measured box heights (px).
    config : TrackerConfig

    Returns
    -------
    R : (M, 3, 3) float
        px².
    """
    h = np.maximum(np.asarray(heights, dtype=float), _MIN_HEIGHT_PX)
    sd = np.stack([config.sigma_xy * h, config.sigma_xy * h, config.sigma_s * h], axis=-1)
    return sd[..., :, None] ** 2 * np.eye(N_AXES)


def acceleration_variances(s: float, config: TrackerConfig) -> np.ndarray:
    """Acceleration variances ``q`` of ``(x, y, s)`` for a track of height ``s``.

    ``q_pos = (accel_m_s2 s / assumed_person_height_m)²`` for x and y and
    ``q_s = (scale_accel s)²`` for the height.

    Parameters
    ----------
    s : float
        Track height (px).
    config : TrackerConfig

    Returns
    -------
    q : (3,) float
        (px/s²)².
    """
    s = max(float(s), _MIN_HEIGHT_PX)
    a_px = config.accel_m_s2 * s / config.assumed_person_height_m
    return np.array([a_px**2, a_px**2, (config.scale_accel * s) ** 2])


class _Track:
    """Mutable state of one live track (the tracker's own; callers see :class:`TrackState`)."""

    __slots__ = ("P", "age", "aspect", "confirmed", "detection", "hits", "id", "misses",
                 "probability", "weights", "weights_var", "x")

    def __init__(self, track_id: int, m: Measurement, index: int,
                 config: TrackerConfig) -> None:
        z = m.z
        v_px = config.initial_speed_m_s * z[2] / config.assumed_person_height_m
        v_sd = np.array([v_px, v_px, config.initial_scale_rate * z[2]])
        self.id = track_id
        self.x = np.concatenate([z, np.zeros(N_AXES)])
        self.P = np.zeros((2 * N_AXES, 2 * N_AXES))
        self.P[:N_AXES, :N_AXES] = measurement_noise(z[2:3], config)[0]
        self.P[N_AXES:, N_AXES:] = np.diag(v_sd**2)
        self.aspect = float(m.box[2] / m.box[3])
        g = config.existence_gain if config.birth_gain is None else config.birth_gain
        self.probability = g * m.probability
        self.confirmed = self.probability > config.confirm
        # The weights' filter has the same variance on each of the four weights (same
        # process and measurement variances, updated together), so one scalar carries it;
        # inf = never measured (uniform weights, the first measurement is taken as is).
        self.weights = np.full(len(EXPERT_ANGLES_DEG), 1.0 / len(EXPERT_ANGLES_DEG))
        self.weights_var = np.inf
        self.age = 0
        self.hits = 1
        self.misses = 0
        self.detection: int | None = index
        self._update_weights(m.weights, config)

    def predict(self, dt: float, config: TrackerConfig) -> None:
        q = acceleration_variances(self.x[2], config)
        self.x, self.P = kalman_predict(self.x, self.P, cv_transition(dt),
                                        cv_process_noise(dt, q))
        self.weights_var += config.orientation_process_var * dt
        self.detection = None

    def update(self, m: Measurement, index: int, R: np.ndarray, config: TrackerConfig) -> None:
        self.x, self.P, _, _ = kalman_update(self.x, self.P, m.z, MEASUREMENT_MATRIX, R)
        g = config.existence_gain
        self.probability = (1.0 - g) * self.probability + g * m.probability
        self.confirmed = self.confirmed or self.probability > config.confirm
        a = config.aspect_gain
        self.aspect = (1.0 - a) * self.aspect + a * float(m.box[2] / m.box[3])
        self._update_weights(m.weights, config)
        self.age += 1
        self.hits += 1
        self.misses = 0
        self.detection = index

    def miss(self, config: TrackerConfig, occluded: bool = False) -> None:
        g = config.existence_gain if config.miss_gain is None else config.miss_gain
        if occluded and self.confirmed and config.occluded_miss_gain is not None:
            g = config.occluded_miss_gain
        self.probability *= 1.0 - g
        self.age += 1
        self.misses += 1
        self.detection = None

    def _update_weights(self, z: np.ndarray | None, config: TrackerConfig) -> None:
        if z is None:
            return
        r = config.orientation_measurement_var
        if np.isinf(self.weights_var):
            w, self.weights_var = z, r
        else:
            k = self.weights_var / (self.weights_var + r)
            w = self.weights + k * (z - self.weights)
            self.weights_var = (1.0 - k) * self.weights_var
        w = np.clip(w, 0.0, None)
        self.weights = w / w.sum()

    def state_box(self) -> np.ndarray:
        """The box ``[x, y, w, h]`` (px) of the current state."""
        cx, foot, s = self.x[:N_AXES]
        h = max(float(s), _MIN_HEIGHT_PX)
        w = h * self.aspect
        return np.array([cx - w / 2.0, foot - h, w, h])

    def state(self, config: TrackerConfig) -> TrackState:
        pdf = wrapped_gaussian_pdf(self.weights[None], sigma_deg=config.sigma_deg)[0]
        return TrackState(
            id=self.id, box=_frozen(self.state_box()),
            velocity=_frozen(self.x[N_AXES:]), covariance=_frozen(self.P),
            probability=float(self.probability), weights=_frozen(self.weights),
            pdf=_frozen(pdf), orientation_deg=float(np.argmax(pdf)) * 360.0 / N_BINS,
            age=self.age, hits=self.hits, misses=self.misses, confirmed=self.confirmed,
            detection=self.detection)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


class Tracker:
    """Multi-person tracker: Kalman filters on (centre x, foot row, height), global
    nearest-neighbour assignment inside a Mahalanobis gate, existence low-pass.

    Parameters
    ----------
    config : TrackerConfig, optional
        Defaults to ``TrackerConfig()``.

    Examples
    --------
    >>> tracker = Tracker()
    >>> states = tracker.step([Measurement(np.array([100., 50., 40., 100.]), 0.9)], dt=0.1)
    >>> states[0].id, states[0].confirmed
    (1, False)
    """

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config if config is not None else TrackerConfig()
        self._tracks: list[_Track] = []
        self._next_id = 1

    @property
    def tracks(self) -> list[TrackState]:
        """The live tracks (confirmed or not), sorted by id."""
        return [t.state(self.config) for t in self._tracks]

    def predict(self, dt: float) -> None:
        """Move every live track ``dt`` seconds ahead.

        Parameters
        ----------
        dt : float
            Time since the previous frame (s), > 0 (skipped frames give a larger ``dt``).

        Raises
        ------
        DataError
            ``dt`` not finite or not > 0.
        """
        dt = _check_dt(dt)
        for track in self._tracks:
            track.predict(dt, self.config)

    def distances(self, measurements: Sequence[Measurement]) -> np.ndarray:
        """Squared Mahalanobis distances of the live tracks' predictions to ``measurements``.

        Parameters
        ----------
        measurements : sequence of Measurement, length M

        Returns
        -------
        d2 : (T, M) float
            Rows in track-id order.
        """
        measurements = _check_measurements(measurements)
        R = measurement_noise(np.array([m.box[3] for m in measurements]), self.config)
        d2, _ = self._pair_costs(measurements, R)
        return d2

    def update(self, measurements: Sequence[Measurement]) -> list[TrackState]:
        """Take this frame's detections: gate, assign, update, coast, delete, give birth.

        Parameters
        ----------
        measurements : sequence of Measurement
            This frame's detections (may be empty).

        Returns
        -------
        tracks : list of TrackState
            The live tracks (confirmed or not), sorted by id.

        Raises
        ------
        DataError
            An item that is not a :class:`Measurement`.
        """
        config = self.config
        measurements = _check_measurements(measurements)
        R = measurement_noise(np.array([m.box[3] for m in measurements]), config)
        d2, logdet = self._pair_costs(measurements, R)
        # Cost = the Gaussian's negative log-likelihood (up to 1/2 and a constant): without
        # ln det S a coasting track, whose grown S shrinks every d², would take detections
        # from a track that was just updated.
        pairs = assign(d2 + logdet, d2 <= config.gate)
        matched_tracks = {i for i, _ in pairs}
        matched_measurements = {j for _, j in pairs}
        for i, j in pairs:
            self._tracks[i].update(measurements[j], j, R[j], config)
        survivors = []
        hidden = self._occluded(matched_tracks)
        for i, track in enumerate(self._tracks):
            if i not in matched_tracks:
                track.miss(config, bool(hidden[i]))
                if track.probability < config.delete:
                    continue
            survivors.append(track)
        for j, m in enumerate(measurements):
            if j not in matched_measurements and m.probability >= config.birth_probability:
                survivors.append(_Track(self._next_id, m, j, config))
                self._next_id += 1
        self._tracks = survivors
        return self.tracks

    def update_orientation(self, track_id: int, weights: np.ndarray) -> None:
        """Filter one track's orientation weights with a measurement made after
        :meth:`update` (the pipeline runs the orientation term only on some matched tracks).

        Parameters
        ----------
        track_id : int
            A live track.
        weights : (4,) float
            Non-negative mixture weights (front, right, back, left) summing to 1.

        Raises
        ------
        DataError
            No live track has that id, or the weights are not 4 non-negative numbers
            summing to 1.
        """
        w = Measurement(np.array([0.0, 0.0, 1.0, 1.0]), 1.0, weights).weights
        for track in self._tracks:
            if track.id == track_id:
                track._update_weights(w, self.config)
                return
        raise DataError(f"no live track has id {track_id}")

    def step(self, measurements: Sequence[Measurement], dt: float) -> list[TrackState]:
        """:meth:`predict` by ``dt`` seconds, then :meth:`update` with ``measurements``."""
        self.predict(dt)
        return self.update(measurements)

    def _occluded(self, matched: set[int]) -> np.ndarray:
        """``(T,)`` bool: the unmatched tracks whose boxes are at least ``occluded_share``
        covered by the boxes of nearer (lower foot row) matched or confirmed tracks (the
        cover of several occluders as ``1 - prod(1 - share_k)``)."""
        n = len(self._tracks)
        if self.config.occluded_miss_gain is None or n < 2:
            return np.zeros(n, bool)
        boxes = np.array([t.state_box() for t in self._tracks])
        share = box_intersections(boxes, boxes) / np.maximum(
            boxes[:, 2] * boxes[:, 3], 1e-9)[:, None]
        is_matched = np.isin(np.arange(n), list(matched))
        occluder = is_matched | np.array([t.confirmed for t in self._tracks])
        foot = boxes[:, 1] + boxes[:, 3]
        nearer = (foot[None] > foot[:, None]) & occluder[None]
        np.fill_diagonal(nearer, False)
        cover = 1.0 - np.prod(np.where(nearer, 1.0 - share, 1.0), axis=1)
        return ~is_matched & (cover >= self.config.occluded_share)

    def _pair_costs(self, measurements: list[Measurement], R: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """(T, M) squared Mahalanobis distances and ``ln det S`` of every pair; ``R``
        (M, 3, 3) the measurements' covariances."""
        n_tracks, n_meas = len(self._tracks), len(measurements)
        if n_tracks == 0 or n_meas == 0:
            return np.zeros((n_tracks, n_meas)), np.zeros((n_tracks, n_meas))
        H = MEASUREMENT_MATRIX
        z = np.stack([m.z for m in measurements])
        x_pred = np.stack([H @ t.x for t in self._tracks])
        hph = np.stack([H @ t.P @ H.T for t in self._tracks])
        S = hph[:, None] + R[None]
        innovation = z[None] - x_pred[:, None]
        return mahalanobis2(innovation, S), np.linalg.slogdet(S)[1]


def _check_dt(dt: float) -> float:
    dt = float(dt)
    if not (np.isfinite(dt) and dt > 0):
        raise DataError(f"tracker time step {dt} s: expected > 0 (frame timestamps must "
                        "increase)")
    return dt


def _check_measurements(measurements: Sequence[Measurement]) -> list[Measurement]:
    items = list(measurements)
    for j, m in enumerate(items):
        if not isinstance(m, Measurement):
            raise DataError(f"tracker measurement {j} is a {type(m).__name__}: expected a "
                            "frogcli.models.tracker.Measurement")
    return items
