"""Tracker of ``frog run``: Kalman pieces by hand, gating, assignment, life cycle, ids,
crossing people, orientation smoothing, invariants."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from frogcli.errors import ConfigError, DataError
from frogcli.models.tracker import (
    MEASUREMENT_MATRIX,
    Measurement,
    Tracker,
    TrackerConfig,
    acceleration_variances,
    assign,
    cv_process_noise,
    cv_transition,
    kalman_predict,
    kalman_update,
    mahalanobis2,
    measurement_noise,
)

FOOT = 400.0


def person(cx: float, h: float = 100.0, p: float = 1.0, foot: float = FOOT,
           aspect: float = 0.4, weights: list[float] | None = None) -> Measurement:
    """A detection whose box has bottom centre (cx, foot) and height h (px)."""
    w = aspect * h
    return Measurement(np.array([cx - w / 2, foot - h, w, h]), p,
                       None if weights is None else np.array(weights))


# --- Kalman pieces -------------------------------------------------------------------------

def test_kalman_1d_by_hand() -> None:
    # State [p, v], dt = 0.5, q = 4 (units/s²)²:
    # F = [[1, .5], [0, 1]], Q = 4 [[.5^4/4, .5^3/2], [.5^3/2, .5^2]] = [[.0625, .25], [.25, 1]]
    F = cv_transition(0.5, n_axes=1)
    Q = cv_process_noise(0.5, 4.0)
    np.testing.assert_allclose(F, [[1.0, 0.5], [0.0, 1.0]])
    np.testing.assert_allclose(Q, [[0.0625, 0.25], [0.25, 1.0]])
    # x = [2, 4], P = diag(1, 2): x' = [4, 4];
    # F P F^T = [[1 + .25 * 2, .5 * 2], [1, 2]] = [[1.5, 1], [1, 2]], + Q
    x, P = kalman_predict(np.array([2.0, 4.0]), np.diag([1.0, 2.0]), F, Q)
    np.testing.assert_allclose(x, [4.0, 4.0])
    np.testing.assert_allclose(P, [[1.5625, 1.25], [1.25, 3.0]])
    # z = 5, H = [1, 0], R = .4375: S = 2, nu = 1, K = [1.5625, 1.25] / 2 = [.78125, .625]
    # x+ = [4.78125, 4.625]; P+ = P - K S K^T
    x, P, nu, S = kalman_update(x, P, np.array([5.0]), np.array([[1.0, 0.0]]),
                                np.array([[0.4375]]))
    np.testing.assert_allclose(nu, [1.0])
    np.testing.assert_allclose(S, [[2.0]])
    np.testing.assert_allclose(x, [4.78125, 4.625])
    np.testing.assert_allclose(P, [[0.341796875, 0.2734375], [0.2734375, 2.21875]])
    np.testing.assert_allclose(mahalanobis2(nu, S), 0.5)


def test_process_noise_three_axes() -> None:
    dt = 0.5
    Q = cv_process_noise(dt, np.array([4.0, 1.0, 9.0]))
    # per axis q [[dt^4/4, dt^3/2], [dt^3/2, dt^2]] = q [[1/64, 1/16], [1/16, 1/4]]
    expected = np.zeros((6, 6))
    for axis, q in enumerate([4.0, 1.0, 9.0]):
        p, v = axis, axis + 3
        expected[p, p], expected[p, v] = q / 64, q / 16
        expected[v, p], expected[v, v] = q / 16, q / 4
    np.testing.assert_allclose(Q, expected)
    F = cv_transition(dt)
    np.testing.assert_allclose(F[:3, 3:], 0.5 * np.eye(3))
    np.testing.assert_allclose(F[3:, :3], 0.0)


def test_mahalanobis_batched() -> None:
    nu = np.array([[1.0, 2.0, 0.0], [3.0, 0.0, 3.0]])
    S = np.array([np.diag([1.0, 4.0, 9.0]), np.diag([9.0, 1.0, 9.0])])
    np.testing.assert_allclose(mahalanobis2(nu, S), [1.0 + 1.0, 1.0 + 1.0])
    # a correlated S: [[2, 1], [1, 2]]^-1 = [[2, -1], [-1, 2]] / 3; nu = [1, 1] -> 2/3
    np.testing.assert_allclose(mahalanobis2(np.array([1.0, 1.0]),
                                            np.array([[2.0, 1.0], [1.0, 2.0]])), 2.0 / 3.0)


def test_track_noise_scales_with_height() -> None:
    # q_pos = (1.5 m/s² * 200 px / 1.7 m)^2 = 176.47^2; q_s = (0.3 * 200)^2 = 60^2
    config = TrackerConfig()
    np.testing.assert_allclose(acceleration_variances(200.0, config),
                               [31141.868512, 31141.868512, 3600.0])
    tracker = Tracker(config)
    tracker.update([person(300.0, h=200.0)])
    P0 = tracker.tracks[0].covariance
    # birth: position covariance = R of the box: (0.05 * 200)^2 = 100, (0.07 * 200)^2 = 196;
    # velocity sd 1.5 m/s * 200 / 1.7 = 176.47 px/s and 0.5 * 200 = 100 px/s
    np.testing.assert_allclose(np.diag(P0), [100.0, 100.0, 196.0, 31141.868512,
                                             31141.868512, 10000.0])
    tracker.predict(0.2)
    F = cv_transition(0.2)
    np.testing.assert_allclose(tracker.tracks[0].covariance - F @ P0 @ F.T,
                               cv_process_noise(0.2, [31141.868512, 31141.868512, 3600.0]),
                               rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(measurement_noise(np.array([200.0]), config)[0],
                               np.diag([100.0, 100.0, 196.0]))


# --- gating and assignment -----------------------------------------------------------------

def test_gate_is_the_chi_square_quantile() -> None:
    assert TrackerConfig().gate == pytest.approx(11.3449, abs=1e-4)  # chi2(3) at 0.99
    assert TrackerConfig(gate_probability=0.95).gate == pytest.approx(7.8147, abs=1e-4)


@pytest.mark.parametrize("factor, matched", [(0.98, True), (1.02, False)])
def test_gate_inside_outside(factor: float, matched: bool) -> None:
    tracker = Tracker()
    tracker.update([person(300.0)])
    tracker.predict(0.1)
    # only x differs and the covariance is block-diagonal per axis: d² = dx² / S_xx,
    # S_xx = P_xx + (0.05 * 100)^2
    s_xx = tracker.tracks[0].covariance[0, 0] + 25.0
    dx = np.sqrt(factor * tracker.config.gate * s_xx)
    probe = [person(300.0 + dx)]
    np.testing.assert_allclose(tracker.distances(probe), [[factor * tracker.config.gate]])
    states = tracker.update(probe)
    if matched:
        assert [(s.id, s.detection, s.misses) for s in states] == [(1, 0, 0)]
    else:
        assert [(s.id, s.detection, s.misses) for s in states] == [(1, None, 1), (2, 0, 0)]


def test_assign_is_the_global_optimum() -> None:
    # greedy takes (0, 0) = 1 first and must then pay 100; the optimum pays 2 + 2
    cost = np.array([[1.0, 2.0], [2.0, 100.0]])
    assert assign(cost, np.ones((2, 2), bool)) == [(0, 1), (1, 0)]
    # with a gate: greedy's first pick (0, 0) leaves row 1 with nothing in its gate
    feasible = np.array([[True, True], [True, False]])
    assert assign(cost, feasible) == [(0, 1), (1, 0)]
    # negative costs (ln det S < 0) and an empty gate
    assert assign(cost - 50.0, feasible) == [(0, 1), (1, 0)]
    assert assign(cost, np.zeros((2, 2), bool)) == []
    assert assign(np.zeros((0, 3)), np.zeros((0, 3), bool)) == []
    # more rows than columns: the row outside every gate stays unassigned
    assert assign(np.array([[3.0], [1.0], [2.0]]), np.array([[True], [False], [True]])) \
        == [(2, 0)]


def test_tracker_assignment_not_greedy() -> None:
    tracker = Tracker()
    tracker.update([person(300.0), person(340.0)])
    tracker.predict(0.1)
    sd = np.sqrt(tracker.tracks[0].covariance[0, 0] + 25.0)
    x1, x2 = 300.0, 300.0 + 2.5 * sd  # move track 2 where the test wants it
    tracker = Tracker()
    tracker.update([person(x1), person(x2)])
    tracker.predict(0.1)
    # M1 is 1.5 sd from track 1 and 1.0 from track 2; M2 4.5 sd from track 1 (outside the
    # 3.37 sd gate) and 2.0 from track 2. Greedy: (2, M1), then track 1 has no M2 -> a
    # missed track and a birth; optimal: (1, M1) + (2, M2).
    measurements = [person(x1 + 1.5 * sd), person(x1 + 4.5 * sd)]
    np.testing.assert_allclose(tracker.distances(measurements),
                               [[2.25, 20.25], [1.0, 4.0]], rtol=1e-9)
    states = tracker.update(measurements)
    assert [(s.id, s.detection) for s in states] == [(1, 0), (2, 1)]


def test_log_det_keeps_a_coasting_track_from_stealing() -> None:
    # Track 1 (x = 300) is certain, then stops being detected and coasts with a growing
    # covariance; track 2 is born at 420 and detected with a zig-zag. Once track 1's S is
    # wide, its d² to track 2's detection is smaller than track 2's own: d² alone would
    # hand the detection to the coasting track; d² + ln det S does not.
    tracker = Tracker(TrackerConfig(existence_gain=0.1))
    for _ in range(30):
        tracker.step([person(300.0)], 0.1)
    tracker.step([person(420.0)], 0.1)
    coasting_closer = 0
    for x in (430.0, 425.0, 440.0, 430.0, 445.0, 435.0):
        tracker.predict(0.5)
        d2 = tracker.distances([person(x)])[:, 0]
        coasting_closer += int(d2[0] < d2[1])
        states = tracker.update([person(x)])
        assert [(s.id, s.detection) for s in states] == [(1, None), (2, 0)]
    assert coasting_closer >= 2


# --- life cycle ----------------------------------------------------------------------------

@pytest.mark.parametrize("p_det, confirm_age, misses_to_delete", [(0.6, 3, 3), (1.0, 1, 4)])
def test_life_cycle_by_hand(p_det: float, confirm_age: int, misses_to_delete: int) -> None:
    # p_n = P (1 - 0.7^(n + 1)) after n + 1 detections. P = 0.6: 0.18, 0.306, 0.3942, 0.45594
    # -> confirmed at age 3; misses: 0.319158, 0.2234106, 0.15638742 -> deleted at the 3rd.
    # P = 1: 0.3, 0.51 (confirmed at age 1), 0.657, 0.7599; misses 0.53193, 0.372351,
    # 0.2606457, 0.18245199 -> deleted at the 4th.
    tracker = Tracker()
    p = 0.0
    for age in range(4):
        (state,) = tracker.step([person(300.0, p=p_det)], 0.1)
        p = 0.7 * p + 0.3 * p_det
        assert state.probability == pytest.approx(p_det * (1 - 0.7 ** (age + 1)))
        assert state.probability == pytest.approx(p)
        assert state.confirmed == (age >= confirm_age)
        assert (state.id, state.age, state.hits, state.misses) == (1, age, age + 1, 0)
    for miss in range(1, misses_to_delete):
        (state,) = tracker.step([], 0.1)
        p *= 0.7
        assert state.probability == pytest.approx(p)
        assert state.confirmed  # latched, though p < 0.4 now
        assert (state.misses, state.hits, state.age, state.detection) == (miss, 4, 3 + miss,
                                                                          None)
    assert tracker.step([], 0.1) == []
    assert tracker.tracks == []


def test_confirmation_latched_and_deletion_only_after_a_miss() -> None:
    # P = 1 three times: 0.3, 0.51, 0.657 (confirmed); then matched with P = 0.1:
    # 0.4899, 0.37293, 0.291051, 0.2337357, 0.19361499, 0.16553049: below 0.4 and even
    # below 0.2, but matched: confirmed and alive
    tracker = Tracker()
    for _ in range(3):
        tracker.step([person(300.0)], 0.1)
    expected = [0.4899, 0.37293, 0.291051, 0.2337357, 0.19361499, 0.16553049]
    for p in expected:
        (state,) = tracker.step([person(300.0, p=0.1)], 0.1)
        assert state.probability == pytest.approx(p)
        assert state.confirmed
    assert tracker.step([], 0.1) == []  # 0.1655 * 0.7 < 0.2


@pytest.mark.parametrize("occluded_gain", [0.05, None])
def test_a_track_hidden_behind_a_nearer_one_coasts_longer(occluded_gain: float | None) -> None:
    # A (near: foot row 420, 200 px) covers B (far: foot row 380, 120 px) whole; C (far,
    # beside them) is not covered. Three frames of all three: B and C reach 0.657, confirmed.
    # Then only A is detected: B's misses are occlusions, p <- 0.95 p (0.657 -> below 0.2 at
    # the 24th), C's plain misses, p <- 0.7 p (deleted at the 4th). Without the occlusion gain
    # both go at the 4th.
    tracker = Tracker(TrackerConfig(occluded_miss_gain=occluded_gain))
    a, b, c = (person(300.0, h=200.0, foot=420.0), person(300.0, h=120.0, foot=380.0),
               person(700.0, h=120.0, foot=380.0))
    for _ in range(3):
        states = tracker.step([a, b, c], 0.1)
    p_b = states[1].probability
    assert p_b == pytest.approx(0.657) and states[1].confirmed
    lives = {2: 0, 3: 0}
    for _ in range(40):
        alive = {s.id for s in tracker.step([a], 0.1)}
        for k in lives:
            lives[k] += k in alive
    assert lives[3] == 3
    if occluded_gain is None:
        assert lives[2] == 3
    else:
        assert lives[2] == int(np.floor(np.log(0.2 / p_b) / np.log(1 - occluded_gain)))
        assert lives[2] == 23


def test_birth_threshold_and_empty_frames() -> None:
    tracker = Tracker()
    assert tracker.update([]) == []
    assert tracker.step([], 0.1) == []
    states = tracker.update([person(100.0, p=0.49), person(300.0, p=0.5), person(500.0, p=1.0)])
    assert [(s.id, s.detection, s.probability) for s in states] == \
        [(1, 1, pytest.approx(0.15)), (2, 2, pytest.approx(0.3))]
    # a miss: 0.15 * 0.7 = 0.105 < 0.2 deleted, 0.3 * 0.7 = 0.21 kept
    assert [(s.id, s.probability) for s in tracker.step([], 0.1)] == [(2, pytest.approx(0.21))]


def test_ids_never_reused() -> None:
    tracker = Tracker()
    ids = []
    for _ in range(3):
        tracker.step([person(300.0)], 0.1)
        ids.append(tracker.tracks[0].id)
        misses = 0
        while tracker.tracks:
            tracker.step([], 0.1)
            misses += 1
        assert misses == 2  # 0.3 -> 0.21 -> 0.147
    assert ids == [1, 2, 3]
    states = tracker.step([person(100.0), person(500.0), person(300.0)], 0.1)
    assert [(s.id, s.detection) for s in states] == [(4, 0), (5, 1), (6, 2)]


def test_box_width_from_the_smoothed_aspect() -> None:
    tracker = Tracker()
    tracker.update([person(300.0, h=100.0, aspect=0.4)])
    (state,) = tracker.step([person(300.0, h=100.0, aspect=0.5)], 0.1)
    # aspect 0.8 * 0.4 + 0.2 * 0.5 = 0.42; the filter's height and position stay 100, 300, 400
    np.testing.assert_allclose(state.box, [300.0 - 21.0, 300.0, 42.0, 100.0], atol=1e-9)
    np.testing.assert_allclose(state.velocity, 0.0, atol=1e-9)


def test_crossing_people_keep_their_ids() -> None:
    # A walks right (200 px/s), B left (-200 px/s), B a little farther (smaller, higher foot);
    # B is hidden while they overlap; frames are 0.1 s or 0.2 s apart (skipped frames), the
    # boxes jittered by 2 px, the detection order alternates.
    rng = np.random.default_rng(3)
    tracker = Tracker()
    dts = [0.1, 0.2] * 12
    times = np.concatenate([[0.0], np.cumsum(dts)])
    ids: dict[str, set[int]] = {"A": set(), "B": set()}
    hidden = 0
    for k, t in enumerate(times):
        truth = {"A": (100.0 + 200.0 * t, 400.0, 200.0), "B": (580.0 - 200.0 * t, 380.0, 170.0)}
        visible = ["A", "B"] if abs(truth["A"][0] - truth["B"][0]) > 60 else ["A"]
        hidden += len(visible) == 1
        order = visible if k % 2 else visible[::-1]
        measurements = [person(truth[n][0] + rng.normal(0, 2), h=truth[n][2] + rng.normal(0, 2),
                               foot=truth[n][1] + rng.normal(0, 2)) for n in order]
        states = tracker.update(measurements) if k == 0 else tracker.step(measurements,
                                                                          dts[k - 1])
        assert len(states) == 2
        for s in states:
            if s.detection is not None:
                ids[order[s.detection]].add(s.id)
        assert len(ids["A"]) == 1 and len(ids["B"]) == 1 and ids["A"] != ids["B"]
        by_id = {s.id: s for s in states}
        for name, (x, _, _) in truth.items():  # B's coasting track too follows B
            box = by_id[min(ids[name])].box
            assert abs(box[0] + box[2] / 2 - x) < 15.0
    assert hidden >= 2
    assert ids == {"A": {1}, "B": {2}} or ids == {"A": {2}, "B": {1}}


def test_deterministic() -> None:
    def run() -> list:
        tracker = Tracker()
        out = []
        for k in range(10):
            out.append(tracker.step([person(100.0 + 7 * k), person(400.0 - 5 * k, p=0.8)], 0.1))
        return [(s.id, s.box.tolist(), s.covariance.tolist(), s.probability) for s in out[-1]]

    assert run() == run()


# --- orientation ---------------------------------------------------------------------------

def test_orientation_converges_and_pdf() -> None:
    first, constant = [0.7, 0.1, 0.1, 0.1], [0.05, 0.85, 0.05, 0.05]
    tracker = Tracker()
    tracker.update([person(300.0, weights=first)])
    np.testing.assert_allclose(tracker.tracks[0].weights, first)
    assert tracker.tracks[0].orientation_deg == 0.0
    for k in range(40):
        (state,) = tracker.step([person(300.0, weights=first if k < 2 else constant)], 0.1)
    np.testing.assert_allclose(state.weights, constant, atol=1e-4)
    assert state.weights.sum() == pytest.approx(1.0)
    assert state.pdf.shape == (360,)
    assert state.pdf.sum() == pytest.approx(1.0)
    assert np.all(state.pdf >= 0)
    assert state.orientation_deg == 90.0  # the right expert
    # symmetric neighbours: the pdf is symmetric about 90 degrees
    np.testing.assert_allclose(state.pdf[60], state.pdf[120], rtol=1e-4)


def test_none_weights_skip_the_orientation_update() -> None:
    z1, z2 = np.array([0.7, 0.1, 0.1, 0.1]), np.array([0.05, 0.85, 0.05, 0.05])
    tracker = Tracker()  # process var 0.05 / s, measurement var 0.04
    tracker.update([person(300.0, weights=z1)])  # w = z1, var = 0.04
    for _ in range(2):  # var 0.045, 0.05; weights unchanged
        (state,) = tracker.step([person(300.0)], 0.1)
        np.testing.assert_allclose(state.weights, z1)
    (state,) = tracker.step([person(300.0, weights=z2)], 0.1)
    # var 0.055, gain 0.055 / 0.095 = 0.578947; w = z1 + k (z2 - z1)
    np.testing.assert_allclose(state.weights, [0.323684, 0.534211, 0.071053, 0.071053],
                               atol=1e-6)


def test_uniform_weights_without_orientation() -> None:
    tracker = Tracker()
    for _ in range(3):
        (state,) = tracker.step([person(300.0)], 0.1)
    np.testing.assert_allclose(state.weights, 0.25)
    # four 45-degree Gaussians 90 degrees apart: nearly flat (a 1.5 % ripple, maxima at
    # the experts' angles)
    assert state.pdf.sum() == pytest.approx(1.0)
    assert state.pdf.max() / state.pdf.min() < 1.03
    # the first weights then are taken as they are
    (state,) = tracker.step([person(300.0, weights=[0.1, 0.1, 0.7, 0.1])], 0.1)
    np.testing.assert_allclose(state.weights, [0.1, 0.1, 0.7, 0.1])
    assert state.orientation_deg == 180.0


# --- invariants ----------------------------------------------------------------------------

frames = st.lists(st.tuples(st.floats(0.01, 3.0), st.booleans(), st.floats(-40.0, 40.0),
                            st.floats(-0.15, 0.15), st.booleans()),
                  min_size=1, max_size=25)


@settings(max_examples=60, deadline=None)
@given(frames)
def test_covariance_stays_symmetric_positive_definite(sequence: list) -> None:
    tracker = Tracker(TrackerConfig(existence_gain=0.1))
    tracker.update([person(300.0, h=150.0), person(600.0, h=60.0)])
    for dt, detected, dx, dh, second in sequence:
        tracker.predict(dt)
        for s in tracker.tracks:
            _check_spd(s.covariance)
        measurements = [person(300.0 + dx, h=150.0 * (1 + dh))] if detected else []
        if second:
            measurements.append(person(600.0 - dx, h=60.0 * (1 - dh)))
        for s in tracker.update(measurements):
            _check_spd(s.covariance)
            assert s.weights.sum() == pytest.approx(1.0)
            assert 0.0 <= s.probability <= 1.0
    ids = [s.id for s in tracker.tracks]
    assert ids == sorted(set(ids))


def _check_spd(P: np.ndarray) -> None:
    np.testing.assert_array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0
    np.linalg.cholesky(P)


# --- validation ----------------------------------------------------------------------------

@pytest.mark.parametrize("dt", [0.0, -0.1, float("nan"), float("inf")])
def test_bad_dt(dt: float) -> None:
    with pytest.raises(DataError, match="time step") as info:
        Tracker().predict(dt)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("box, p, weights", [
    ([1.0, 2.0, 3.0], 0.5, None),
    ([1.0, 2.0, 0.0, 4.0], 0.5, None),
    ([1.0, 2.0, 3.0, float("nan")], 0.5, None),
    ([1.0, 2.0, 3.0, 4.0], 1.5, None),
    ([1.0, 2.0, 3.0, 4.0], 0.5, [0.5, 0.5]),
    ([1.0, 2.0, 3.0, 4.0], 0.5, [0.5, 0.6, 0.0, 0.0]),
    ([1.0, 2.0, 3.0, 4.0], 0.5, [1.2, -0.2, 0.0, 0.0]),
])
def test_bad_measurement(box: list, p: float, weights: list | None) -> None:
    with pytest.raises(DataError) as info:
        Measurement(np.array(box), p, None if weights is None else np.array(weights))
    assert "\n" not in str(info.value)


def test_update_rejects_foreign_items() -> None:
    with pytest.raises(DataError, match="measurement 0"):
        Tracker().update([np.array([1.0, 2.0, 3.0, 4.0])])


@pytest.mark.parametrize("changes", [
    {"gate_probability": 1.0}, {"existence_gain": 0.0}, {"confirm": 0.1},
    {"birth_probability": -0.1}, {"sigma_xy": 0.0}, {"aspect_gain": 1.5},
    {"orientation_measurement_var": float("nan")}, {"occluded_miss_gain": 0.0},
    {"occluded_share": 0.0}, {"birth_gain": 0.0}, {"report_misses": -1},
])
def test_bad_config(changes: dict) -> None:
    with pytest.raises(ConfigError, match="tracker\\.") as info:
        TrackerConfig(**changes)
    assert "\n" not in str(info.value)


def test_measurement_model() -> None:
    m = person(300.0, h=120.0, foot=410.0)
    np.testing.assert_allclose(m.z, [300.0, 410.0, 120.0])
    np.testing.assert_allclose(MEASUREMENT_MATRIX @ np.arange(6.0), [0.0, 1.0, 2.0])


def test_ground_filter_follows_a_walker_and_its_velocity():
    """A person walking at (0.5, -1.0) m/s from (1, 10) m, measured with 2 % stereo noise:
    the filtered position beats the raw measurements and the velocity is found; a coasting
    frame predicts along it; forget drops dead tracks."""
    from frogcli.models.ground_filter import GroundFilter

    rng = np.random.default_rng(0)
    f = GroundFilter()
    truth = np.array([1.0, 10.0])
    v = np.array([0.5, -1.0])
    raw_err, filt_err = [], []
    for k in range(30):
        t = 0.1 * k
        p = truth + v * t
        z = p + rng.normal(0, 0.02 * p[1], 2)
        pos, vel = f.update(7, t, z, stereo=True)
        if k >= 10:
            raw_err.append(np.linalg.norm(z - p))
            filt_err.append(np.linalg.norm(pos - p))
    assert np.mean(filt_err) < 0.7 * np.mean(raw_err)
    np.testing.assert_allclose(vel, v, atol=0.25)
    pos2, _ = f.update(7, 3.0, None, stereo=False)
    np.testing.assert_allclose(pos2, pos + vel * 0.1, atol=1e-9)
    assert f.update(8, 0.0, None, stereo=False) is None
    f.forget({8})
    assert f.update(7, 3.1, None, stereo=False) is None


def test_update_orientation_filters_the_named_track_only():
    tracker = Tracker()
    tracker.update([Measurement(np.array([0.0, 0.0, 40.0, 100.0]), 0.9),
                    Measurement(np.array([300.0, 0.0, 40.0, 100.0]), 0.9)])
    tracker.update_orientation(2, np.array([0.0, 1.0, 0.0, 0.0]))
    states = {t.id: t for t in tracker.tracks}
    assert states[2].orientation_deg == pytest.approx(90.0)
    np.testing.assert_allclose(states[1].weights, 0.25)
    with pytest.raises(DataError, match="no live track"):
        tracker.update_orientation(5, np.array([1.0, 0.0, 0.0, 0.0]))
