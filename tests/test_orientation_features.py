"""Features of the orientation term: the χ² map, the diagonal split, the head blocks."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.kernel_approximation import AdditiveChi2Sampler

from frogcli.features.hog import HogFeatures, HogParams, WindowConvention
from frogcli.features.orientation import (
    HeadHog,
    OrientationFeatures,
    additive_chi2_map,
    head_colour_features,
    orientation_classes,
    split_diagonals,
)


def test_chi2_map_equals_sklearn_sampler() -> None:
    rng = np.random.default_rng(0)
    x = rng.random((20, 30)).astype(np.float32)
    x[x < 0.2] = 0.0
    ours = additive_chi2_map(x)
    theirs = AdditiveChi2Sampler(sample_steps=2).fit_transform(x)
    np.testing.assert_allclose(ours, theirs, rtol=1e-5, atol=1e-6)


def test_chi2_map_approximates_the_kernel() -> None:
    rng = np.random.default_rng(1)
    x, y = rng.random(500), rng.random(500)
    exact = np.sum(2 * x * y / (x + y))
    mapped = additive_chi2_map(x[None], steps=3)[0] @ additive_chi2_map(y[None], steps=3)[0]
    assert mapped == pytest.approx(exact, rel=0.01)
    with pytest.raises(ValueError, match="non-negative"):
        additive_chi2_map(-x[None])


def test_split_diagonals_gives_half_to_each_neighbour() -> None:
    split = split_diagonals(8)
    np.testing.assert_allclose(split.sum(axis=1), 1.0)
    np.testing.assert_allclose(split[1], [0.5, 0.5, 0, 0])   # 45°: front and right
    np.testing.assert_allclose(split[7], [0.5, 0, 0, 0.5])   # 315°: left and front
    np.testing.assert_allclose(split[4], [0, 0, 1, 0])       # 180°: back
    np.testing.assert_array_equal(split_diagonals(4), np.eye(4))
    with pytest.raises(ValueError):
        split_diagonals(6)
    np.testing.assert_array_equal(orientation_classes(np.array([0, 44, 46, 180, 337.4, 338]), 8),
                                  [0, 1, 1, 4, 7, 0])


def test_head_colour_sees_skin_where_the_face_is() -> None:
    windows = np.full((2, 96, 48, 3), 40, np.uint8)          # dark (hair, clothes)
    windows[0, 10:30, 16:32] = (120, 150, 210)               # BGR skin tone on the head
    colour = head_colour_features(windows)
    assert colour.shape == (2, 48)
    skin = colour[:, 0::4]
    assert skin[0].min() == 1.0 and skin[1].max() == 0.0


def test_head_hog_and_term_features_shapes() -> None:
    window, params = WindowConvention(), HogParams()
    rng = np.random.default_rng(2)
    windows = rng.integers(0, 255, (3, 96, 48, 3), dtype=np.uint8)
    head = HeadHog()
    assert head.compute(windows).shape == (3, head.n_features)
    hog = HogFeatures(window, params).compute(windows)
    feats = OrientationFeatures(window, params, head=True).compute(windows, hog)
    assert feats.shape == (3, 1980 + 3960 + head.n_features + 48)
    np.testing.assert_array_equal(feats[:, :1980], hog)
    plain = OrientationFeatures(window, params, head=False).compute(windows, hog)
    assert plain.shape == (3, 1980 + 3960)
    # the regions scale with the window: a 64x128 window gives the same layout
    big = rng.integers(0, 255, (1, 128, 64, 3), dtype=np.uint8)
    assert head.compute(big).shape == (1, head.n_features)
