"""Learned features: the patch dictionary (k-means on whitened colour patches)."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.linear_model import LogisticRegression

from frogcli.features.learned import PatchDictionary, PatchDictionaryParams

SMALL = PatchDictionaryParams(centroids=16, patch=4, width=16, grids=((2, 2), (3, 1)),
                              samples=4000)


def _stripes(n: int, vertical: bool, seed: int) -> np.ndarray:
    """``n`` 16×32 windows of noisy stripes of random period, phase and colours."""
    rng = np.random.default_rng(seed)
    out = np.empty((n, 32, 16, 3), np.uint8)
    yy, xx = np.mgrid[0:32, 0:16]
    for i in range(n):
        period = rng.uniform(3.0, 6.0)
        coord = xx if vertical else yy
        wave = (np.sin(2 * np.pi * coord / period + rng.uniform(0, 2 * np.pi)) > 0)[..., None]
        a, b = rng.integers(0, 256, 3), rng.integers(0, 256, 3)
        img = np.where(wave, a, b) + rng.normal(0, 8, (32, 16, 3))
        out[i] = np.clip(img, 0, 255).astype(np.uint8)
    return out


def _reference_codes(d: PatchDictionary, window: np.ndarray) -> np.ndarray:
    """The codes of one model-size window, patch by patch and region by region."""
    p = d.params
    img = window.astype(np.float64)
    h, w = img.shape[0] - p.patch + 1, img.shape[1] - p.patch + 1
    act = np.zeros((h, w, p.centroids))
    for y in range(h):
        for x in range(w):
            patch = img[y:y + p.patch, x:x + p.patch].transpose(2, 0, 1).ravel()
            patch = (patch - patch.mean()) / np.sqrt(patch.var() + p.contrast_eps)
            z = (patch - d.mean) @ d.whiten
            dist = np.sqrt(((z[None] - d.centroids) ** 2).sum(axis=1))
            act[y, x] = np.maximum(0.0, dist.mean() - dist)
    sums = []
    for rows, cols in p.grids:
        ys = np.linspace(0, h, rows + 1).astype(int)
        xs = np.linspace(0, w, cols + 1).astype(int)
        sums += [act[ys[r]:ys[r + 1], xs[c]:xs[c + 1]].sum(axis=(0, 1))
                 for r in range(rows) for c in range(cols)]
    return np.sqrt(np.concatenate(sums))


def test_codes_equal_the_patch_by_patch_definition() -> None:
    windows = np.concatenate([_stripes(10, True, 0), _stripes(10, False, 1)])
    d = PatchDictionary.fit(windows, SMALL, seed=0)
    codes = d.encode(windows[[0, 15]])
    assert codes.shape == (2, SMALL.n_features) == (2, (2 * 2 + 3 * 1) * 16)
    assert codes.dtype == np.float32 and (codes >= 0).all()
    for k, i in enumerate((0, 15)):
        np.testing.assert_allclose(codes[k], _reference_codes(d, windows[i]), rtol=2e-3,
                                   atol=2e-3)


def test_whitening_decorrelates_the_patches() -> None:
    windows = _stripes(40, True, 2)
    d = PatchDictionary.fit(windows, SMALL, seed=0)
    from frogcli.features.learned import _normalised, _patches

    x = _normalised(_patches(windows.astype(np.float32), SMALL.patch), SMALL.contrast_eps)
    cov = np.cov(((x - d.mean) @ d.whiten).T)
    # ZCA: the patch covariance's eigenvalues l become l / (l + eps): near 1 where the
    # patches vary, never above 1
    values = np.linalg.eigvalsh(cov)[::-1]
    assert values.max() < 1.05
    assert values[:8].min() > 0.85


def test_codes_tell_textures_apart_and_fit_is_seeded() -> None:
    train = np.concatenate([_stripes(30, True, 3), _stripes(30, False, 4)])
    test = np.concatenate([_stripes(20, True, 5), _stripes(20, False, 6)])
    labels = np.r_[np.zeros(30), np.ones(30)]
    d = PatchDictionary.fit(train, SMALL, seed=0)
    clf = LogisticRegression(C=1.0, max_iter=2000).fit(d.encode(train), labels)
    assert clf.score(d.encode(test), np.r_[np.zeros(20), np.ones(20)]) >= 0.95
    again = PatchDictionary.fit(train, SMALL, seed=0)
    np.testing.assert_array_equal(again.centroids, d.centroids)
    np.testing.assert_array_equal(again.encode(test), d.encode(test))
    other = PatchDictionary.fit(train, SMALL, seed=1)
    assert not np.array_equal(other.centroids, d.centroids)


def test_windows_of_another_size_are_resampled() -> None:
    windows = _stripes(12, True, 7)
    d = PatchDictionary.fit(windows, SMALL, seed=0)
    large = np.stack([np.repeat(np.repeat(w, 2, axis=0), 2, axis=1) for w in windows[:3]])
    np.testing.assert_allclose(d.encode(large), d.encode(windows[:3]), rtol=1e-4, atol=1e-4)
    assert d.encode(windows[:0]).shape == (0, SMALL.n_features)


def test_box_reads_a_part_of_the_window() -> None:
    """A box's codes are the codes of that part cut out and read as a window."""
    import dataclasses

    windows = _stripes(12, False, 9)
    large = np.stack([np.repeat(np.repeat(w, 2, axis=0), 2, axis=1) for w in windows])  # 32x64
    boxed = dataclasses.replace(SMALL, box=(0.25, 0.125, 0.75, 0.625))  # 16x32 px of 32x64
    d = PatchDictionary.fit(large[:, 8:40, 8:24], SMALL, seed=0)
    d_box = PatchDictionary.fit(large, boxed, seed=0)
    np.testing.assert_array_equal(d_box.centroids, d.centroids)
    np.testing.assert_array_equal(d_box.encode(large), d.encode(large[:, 8:40, 8:24]))


def test_bad_layouts_and_arrays_are_refused() -> None:
    with pytest.raises(ValueError, match="too small"):
        PatchDictionaryParams(patch=8, width=10, grids=((1, 8),))
    with pytest.raises(ValueError, match="box"):
        PatchDictionaryParams(box=(0.5, 0.0, 0.4, 1.0))
    with pytest.raises(ValueError, match="centroids"):
        PatchDictionaryParams(centroids=1)
    d = PatchDictionary.fit(_stripes(8, True, 8), SMALL, seed=0)
    with pytest.raises(ValueError, match="do not fit"):
        PatchDictionary(SMALL, d.mean, d.whiten, d.centroids[:3])
    with pytest.raises(ValueError, match="BGR windows"):
        d.encode(np.zeros((2, 32, 16), np.uint8))
