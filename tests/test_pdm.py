"""PDM: projection / back-projection, Jacobian, Procrustes properties, learning from 2-D views."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from frogcli.errors import DataError
from frogcli.models.pdm import (
    MIRROR_68,
    PDM,
    generalised_procrustes,
    mirror_points,
    procrustes,
    rotation_matrix,
)
from frogcli.synth.faces import template_face


def _toy_pdm(n_modes: int = 4, seed: int = 0) -> PDM:
    rng = np.random.default_rng(seed)
    mean = template_face()
    mean -= mean.mean(axis=0)
    q, _ = np.linalg.qr(rng.normal(size=(mean.size, n_modes)))
    return PDM(mean=mean, modes=q.reshape(68, 3, n_modes),
               eigenvalues=np.linspace(0.01, 0.002, n_modes))


angles = st.floats(-0.5, 0.5)


@settings(max_examples=30, deadline=None)
@given(s=st.floats(40, 200), rx=angles, ry=angles, rz=st.floats(-1.0, 1.0),
       tx=st.floats(-50, 300), ty=st.floats(-50, 300),
       q=st.lists(st.floats(-0.08, 0.08), min_size=4, max_size=4))
def test_fit_recovers_projected_parameters(s, rx, ry, rz, tx, ty, q) -> None:
    """project -> fit (back-projection) -> project returns the same shape and parameters."""
    pdm = _toy_pdm()
    p = np.array([s, rx, ry, rz, tx, ty, *q])
    shape = pdm.project(p)
    fitted = pdm.fit(shape, reg=0.0, yaw_starts=(-0.4, 0.0, 0.4))
    assert np.abs(pdm.project(fitted) - shape).max() < 1e-3 * s
    assert fitted[0] == pytest.approx(s, rel=1e-3)
    assert fitted[3] == pytest.approx(rz, abs=1e-3)


def test_jacobian_matches_finite_differences() -> None:
    pdm = _toy_pdm()
    p = np.array([80.0, 0.2, -0.3, 0.4, 10.0, 20.0, 0.05, -0.02, 0.01, 0.03])
    J = pdm.jacobian(p)
    eps = 1e-6
    for k in range(len(p)):
        dp = np.zeros_like(p)
        dp[k] = eps
        num = (pdm.project(p + dp) - pdm.project(p - dp)).ravel() / (2 * eps)
        np.testing.assert_allclose(J[:, k], num, atol=1e-4)


def test_rotation_is_orthonormal_and_rz_is_in_plane() -> None:
    R = rotation_matrix(0.3, -0.2, 0.7)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    # rz rotates the projection in the image plane: (s, rz, t) are a 2-D similarity
    pdm = _toy_pdm()
    a = pdm.project(np.array([1.0, 0.3, -0.2, 0.0, 0, 0, 0, 0, 0, 0]))
    b = pdm.project(np.array([1.0, 0.3, -0.2, 0.7, 0, 0, 0, 0, 0, 0]))
    c, s = np.cos(0.7), np.sin(0.7)
    np.testing.assert_allclose(a @ np.array([[c, -s], [s, c]]).T, b, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(scale=st.floats(0.1, 10), angle=st.floats(-3.1, 3.1),
       tx=st.floats(-100, 100), ty=st.floats(-100, 100))
def test_procrustes_recovers_a_similarity(scale, angle, tx, ty) -> None:
    src = template_face()[:, :2]
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    dst = scale * src @ rot.T + [tx, ty]
    k, r, t = procrustes(src, dst)
    assert k == pytest.approx(scale, rel=1e-9)
    np.testing.assert_allclose(r, rot, atol=1e-9)
    np.testing.assert_allclose(k * src @ r.T + t, dst, atol=1e-7 * max(1.0, scale * 100))


def test_procrustes_is_least_squares_and_proper() -> None:
    rng = np.random.default_rng(3)
    src = rng.normal(size=(30, 2))
    dst = rng.normal(size=(30, 2))
    k, r, t = procrustes(src, dst)
    assert np.linalg.det(r) == pytest.approx(1.0)
    best = np.square(k * src @ r.T + t - dst).sum()
    for _ in range(20):  # no nearby similarity does better
        dk, da, dt = rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, 0.01, 2)
        c, s = np.cos(da), np.sin(da)
        other = (k + dk) * src @ (np.array([[c, -s], [s, c]]) @ r).T + t + dt
        assert np.square(other - dst).sum() >= best - 1e-12


def test_generalised_procrustes_mean_is_normalised() -> None:
    rng = np.random.default_rng(0)
    base = template_face()[:, :2]
    shapes = []
    for _ in range(10):
        a = rng.uniform(-1, 1)
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        shapes.append(rng.uniform(20, 90) * (base + rng.normal(0, 0.01, base.shape)) @ rot.T
                      + rng.uniform(0, 200, 2))
    aligned, mean = generalised_procrustes(np.stack(shapes))
    np.testing.assert_allclose(mean.mean(axis=0), 0.0, atol=1e-9)
    assert np.sqrt(np.square(mean).sum(axis=1).mean()) == pytest.approx(1.0)
    assert np.sqrt(np.square(aligned - mean).mean()) < 0.05


def test_build_recovers_depth_from_posed_views() -> None:
    """Learnt from 2-D projections only, the mean is the template up to a similarity, with
    the nose in front, and fits of new views recover their yaw."""
    rng = np.random.default_rng(1)
    truth = template_face()
    shapes, yaws = [], []
    for _ in range(120):
        yaw = rng.uniform(-0.6, 0.6)
        R = rotation_matrix(rng.uniform(-0.2, 0.2), yaw, rng.uniform(-0.3, 0.3))
        pts = rng.uniform(60, 120) * (truth + rng.normal(0, 0.003, truth.shape)) @ R[:2].T
        shapes.append(pts + rng.uniform(50, 150, 2))
        yaws.append(yaw)
    pdm = PDM.build(np.stack(shapes), variance=0.95, max_modes=10)
    assert pdm.mean[30, 2] > pdm.mean[:, 2].mean()  # nose tip towards the camera
    box = pdm.mean[:, :2].max(axis=0) - pdm.mean[:, :2].min(axis=0)
    assert box.max() == pytest.approx(1.0)
    # 3-D similarity to the truth (orthogonal Procrustes in 3-D)
    a = pdm.mean - pdm.mean.mean(axis=0)
    b = truth - truth.mean(axis=0)
    u, sig, vt = np.linalg.svd(b.T @ a)
    scale = sig.sum() / np.square(a).sum()
    resid = np.sqrt(np.square(scale * a @ (u @ vt).T - b).sum(axis=1).mean())
    assert resid < 0.02 * np.sqrt(np.square(b).sum(axis=1).mean()) + 0.01
    errors = [abs(pdm.fit(s, yaw_starts=(-0.5, 0.0, 0.5))[2] - y)
              for s, y in zip(shapes[:20], yaws[:20], strict=True)]
    assert np.median(errors) < np.radians(3)


def test_mirror_is_an_involution_and_swaps_eyes() -> None:
    pts = template_face()[:, :2] * 50 + 100
    flipped = mirror_points(pts, 200)
    np.testing.assert_allclose(mirror_points(flipped, 200), pts)
    assert sorted(MIRROR_68.tolist()) == list(range(68))
    assert flipped[36, 0] < flipped[45, 0]  # point 36 is still the image-left eye corner
    np.testing.assert_allclose(flipped[36], [199 - pts[45, 0], pts[45, 1]])
    batch = np.stack([pts, pts + 3.0])  # a batch of shapes mirrors shape by shape
    np.testing.assert_array_equal(mirror_points(batch, 200),
                                  np.stack([mirror_points(s, 200) for s in batch]))


def test_symmetric_template_is_its_own_mirror_and_places_mirrors_mirrored() -> None:
    """The symmetric frontal template equals its mirror; the similarity it fits to a face's
    mirror is the mirror of the one it fits to the face (scale kept, roll negated,
    translation mirrored), which the asymmetric mean's does not give."""
    pdm = _toy_pdm()
    pdm.mean[8, 0] += 0.05  # an asymmetric mean (a chin off the axis)
    template = pdm.symmetric_frontal()
    np.testing.assert_allclose(template[MIRROR_68] * [-1, 1], template, atol=1e-12)
    rng = np.random.default_rng(1)
    pts = pdm.project(np.r_[80.0, 0.1, 0.2, 0.15, 120.0, 90.0, rng.normal(0, 0.03, 4)])
    flipped = mirror_points(pts, 240)
    for symmetric, mirrored in ((True, True), (False, False)):
        a = pdm.similarity_init(pts, n_modes=0, symmetric=symmetric)
        b = pdm.similarity_init(flipped, n_modes=0, symmetric=symmetric)
        expected = np.r_[a[0], 0.0, 0.0, -a[3], 239 - a[4], a[5]]
        assert np.allclose(b, expected, atol=1e-9) == mirrored
    with pytest.raises(ValueError, match="frontal"):
        pdm.similarity_init(pts, yaw=0.3, symmetric=True)
    with pytest.raises(DataError, match="68-point"):
        PDM(mean=pdm.mean[:66], modes=pdm.modes[:66], eigenvalues=pdm.eigenvalues
            ).symmetric_frontal()


def test_arrays_round_trip_and_bad_input() -> None:
    pdm = _toy_pdm()
    back = PDM.from_arrays(pdm.to_arrays("x/"), "x/")
    np.testing.assert_array_equal(back.modes, pdm.modes)
    with pytest.raises(DataError, match="expected"):
        pdm.fit(np.zeros((67, 2)))
    with pytest.raises(DataError):
        PDM.build(np.zeros((2, 68, 2)))
