"""Dense HOG and patch experts: vectorised responses equal the reference, peaks at the truth."""

from __future__ import annotations

import numpy as np
import pytest

from frogcli.errors import ConfigError, NotFittedError
from frogcli.features.hog_maps import hog_map, orientation_channels
from frogcli.models.patch_experts import (
    PatchExperts,
    PatchGeometry,
    SampledMap,
    descriptors_at,
    gather_regions,
    mirrored_descriptors,
    point_descriptors,
)


def test_orientation_channels_put_an_edge_in_its_bin() -> None:
    img = np.zeros((32, 32), np.uint8)
    img[:, 16:] = 200  # vertical edge: gradient along x, angle 0 -> bin 0
    ch = orientation_channels(img, 9)
    assert ch.shape == (32, 32, 9)
    assert ch[:, 15:17].sum(axis=(0, 1)).argmax() == 0
    img_h = img.T.copy()  # horizontal edge: angle pi/2 -> the middle bin
    assert orientation_channels(img_h, 9)[15:17].sum(axis=(0, 1)).argmax() == 4
    np.testing.assert_allclose(ch.sum(axis=2)[:, 16], 200 / 255, rtol=1e-5)


def test_orientation_channels_equal_the_modulo_reference() -> None:
    """Bins and weights as ``(angle mod pi) * n_bins / pi`` gives them, to the bit, with
    gradients at angles 0, pi and 2 pi (which cartToPolar returns just below 2 pi)."""
    import cv2

    rng = np.random.default_rng(3)
    img = cv2.GaussianBlur(rng.integers(0, 255, (40, 50), dtype=np.uint8), (3, 3), 1)
    img = img.astype(np.float32) / 255.0
    img[:, :3] = [0.0, 0.0, 0.2]
    img[:, 1] = -1e-9 * np.arange(40)  # column 1: gx 0.2, gy -2e-9 (angle 2 pi in float32)
    gx = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=1)
    gy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=1)
    mag, ang = cv2.cartToPolar(gx, gy)
    assert (ang == np.float32(2 * np.pi)).any() and (ang == np.float32(np.pi)).any()
    pos = (ang % np.float32(np.pi)) * np.float32(9 / np.pi)
    low = np.floor(pos).astype(np.int32)
    frac = pos - low
    ref = np.zeros((*img.shape, 9), np.float32)
    rows, cols = np.indices(img.shape)
    ref[rows, cols, low % 9] = mag * (1.0 - frac)
    ref[rows, cols, (low + 1) % 9] = mag * frac
    np.testing.assert_array_equal(orientation_channels(img, 9), ref)


def test_hog_map_is_bounded_and_contrast_invariant() -> None:
    rng = np.random.default_rng(0)
    img = (rng.random((40, 50)) * 120 + 60).astype(np.uint8)
    f = hog_map(img, cell=4, n_bins=9, clip=0.4)
    assert f.shape == (40, 50, 9) and f.dtype == np.float32
    assert f.min() >= 0 and f.max() <= 0.4 + 1e-6
    g = hog_map((img.astype(np.float32) * 1.5).clip(0, 255).astype(np.uint8), cell=4)
    assert np.abs(f - g).mean() < 0.1 * f.mean()  # block normalisation removes the gain


def _pattern_image(rng: np.random.Generator, centre: tuple[int, int], size: int = 80
                   ) -> np.ndarray:
    img = rng.normal(128, 12, (size, size))
    x, y = centre
    img[y - 6:y + 7, x - 1:x + 2] = 20      # a plus sign: vertical bar ...
    img[y - 1:y + 2, x - 6:x + 7] = 20      # ... and horizontal bar
    img[y - 3:y + 4, x + 4:x + 8] = 230     # and a bright blob on its right (asymmetric)
    return np.clip(img, 0, 255).astype(np.uint8)


def _train_experts(rng: np.random.Generator, geometry: PatchGeometry) -> PatchExperts:
    offsets = geometry.offsets()
    far = np.flatnonzero(np.hypot(offsets[:, 0], offsets[:, 1]) >= 4)
    pos, neg = [], []
    for _ in range(60):
        c = rng.integers(30, 50, 2)
        fmap = hog_map(_pattern_image(rng, (int(c[0]), int(c[1]))), cell=geometry.cell)
        regions = gather_regions(fmap, c[None].astype(float), geometry)
        centre = np.array([[geometry.window ** 2 // 2]])
        pos.append(descriptors_at(regions, centre, geometry)[:, 0])
        neg.append(descriptors_at(regions, rng.choice(far, (1, 5)), geometry)[0])
    return PatchExperts(geometry, C=1.0).fit(np.stack(pos), np.concatenate(neg)[:, None])


def test_responses_peak_at_the_true_landmark() -> None:
    rng = np.random.default_rng(7)
    g = PatchGeometry(cell=4, n_bins=9, patch_cells=5, window=11, step=2)
    experts = _train_experts(rng, g)
    hits = 0
    for _ in range(10):
        truth = rng.integers(30, 50, 2)
        guess = truth + rng.integers(-6, 7, 2)        # the search starts off the truth
        fmap = hog_map(_pattern_image(rng, (int(truth[0]), int(truth[1]))), cell=g.cell)
        resp = experts.responses(gather_regions(fmap, guess[None].astype(float), g))[0]
        peak = g.offsets()[resp.argmax()] + guess
        hits += int(np.abs(peak - truth).max() <= 1)
    assert hits >= 9


def test_vectorised_responses_equal_the_reference() -> None:
    rng = np.random.default_rng(1)
    g = PatchGeometry(cell=4, n_bins=6, patch_cells=3, window=7, step=2)
    experts = PatchExperts(g)
    experts.weights_ = rng.normal(size=(5, 3, 3, 6)).astype(np.float32)
    experts.bias_ = rng.normal(size=5).astype(np.float32)
    fmap = rng.random((60, 70, 6)).astype(np.float32)
    pts = rng.uniform(0, 70, (5, 2))                    # some near or past the border
    regions = gather_regions(fmap, pts, g)
    fast = experts.logits(regions)
    # reference: explicit descriptor at every window position, then a dot product
    every = np.tile(np.arange(g.window ** 2), (5, 1))
    desc = descriptors_at(regions, every, g)
    ref = np.einsum("lkd,ld->lk", desc, experts.weights_.reshape(5, -1)) + experts.bias_[:, None]
    np.testing.assert_allclose(fast.reshape(5, -1), ref, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(experts.centre_response(regions),
                               experts.responses(regions)[:, 3, 3], rtol=1e-5)
    # the two gather paths (inside: slices; at the border: clipped indices) agree
    inside = rng.uniform(25, 35, (5, 2))
    clipped = gather_regions(fmap, inside, g)
    h, w = fmap.shape[:2]
    grid = (np.arange(g.region) - (g.region - 1) // 2) * g.step
    c = np.rint(inside).astype(int)
    ref_regions = fmap[np.clip(c[:, 1, None] + grid, 0, h - 1)[:, :, None],
                       np.clip(c[:, 0, None] + grid, 0, w - 1)[:, None, :]]
    np.testing.assert_array_equal(clipped, ref_regions)
    # and a descriptor is the HOG sampled at the cell centres around the point
    x, y = np.rint(pts[0]).astype(int)
    x, y = np.clip(x, 12, 57), np.clip(y, 12, 47)
    regions = gather_regions(fmap, np.array([[x, y]], float), g)
    d = descriptors_at(regions, np.array([[g.window ** 2 // 2]]), g)[0, 0].reshape(3, 3, 6)
    np.testing.assert_array_equal(d[1, 1], fmap[y, x])
    np.testing.assert_array_equal(d[0, 2], fmap[y - 4, x + 4])


@pytest.mark.parametrize("step", [1, 2, 3])
def test_sampled_map_gathers_the_same_regions(step: int) -> None:
    """Regions read from the phase copies equal the strided / clipped gathers, inside (odd
    map sizes: padded copies) and past the border (the fallback), for the maps' own step."""
    rng = np.random.default_rng(step)
    g = PatchGeometry(cell=6, n_bins=4, patch_cells=3, window=5, step=step)
    fmap = rng.random((71, 64, 4)).astype(np.float32)
    sampled = SampledMap(fmap)
    half = (g.region - 1) // 2 * step
    inside = np.c_[rng.uniform(half, 63 - half, 30), rng.uniform(half, 70 - half, 30)]
    anywhere = rng.uniform(-5, 75, (30, 2))
    for pts in (inside, anywhere, inside):      # the third reuses the cached copies
        np.testing.assert_array_equal(sampled.regions(pts, g), gather_regions(fmap, pts, g))


def test_point_descriptors_are_the_centre_descriptors_the_experts_classify() -> None:
    """The refinement reads at each point the descriptor the patch experts see at the centre
    of its response map, and the cells one ``cell`` apart around the point."""
    rng = np.random.default_rng(3)
    g = PatchGeometry(cell=6, n_bins=4, patch_cells=3, window=5, step=2)
    fmap = rng.random((80, 70, 4)).astype(np.float32)
    pts = np.c_[rng.uniform(-3, 73, 25), rng.uniform(-3, 83, 25)]
    centre = np.full((len(pts), 1), (g.window * g.window) // 2)
    expected = descriptors_at(gather_regions(fmap, pts, g), centre, g)[:, 0]
    np.testing.assert_array_equal(point_descriptors(fmap, pts, g), expected)
    x, y = 30, 40
    cells = point_descriptors(fmap, np.array([[x + 0.3, y - 0.4]]), g).reshape(3, 3, 4)
    np.testing.assert_array_equal(cells[0, 2], fmap[y - 6, x + 6])


@pytest.mark.parametrize("cell", [4, 5, 6])
def test_mirrored_descriptors_are_those_of_the_mirrored_image(cell: int) -> None:
    """Read from the image's own map, the mirrored image's descriptors equal those of the
    mirrored image's HOG (cells of even and odd side), away from the reflected borders; the
    plain descriptors at the same points do not."""
    rng = np.random.default_rng(cell)
    image = (rng.random((90, 77)) * 255).astype(np.uint8)
    g = PatchGeometry(cell=cell, n_bins=9, patch_cells=5, window=1, step=cell)
    flipped = hog_map(np.ascontiguousarray(image[:, ::-1]), cell=cell)
    pts = np.c_[rng.uniform(3 * cell, 76 - 3 * cell, 40), rng.uniform(3 * cell, 89 - 3 * cell, 40)]
    expected = point_descriptors(flipped, pts, g)
    own = hog_map(image, cell=cell)
    np.testing.assert_allclose(mirrored_descriptors(own, pts, g), expected, atol=1e-5)
    assert np.abs(point_descriptors(own, pts, g) - expected).max() > 0.1


def test_geometry_validation_and_unfitted_use() -> None:
    with pytest.raises(ConfigError, match="multiple of step"):
        PatchGeometry(cell=3, step=2)
    with pytest.raises(ConfigError):
        PatchGeometry(window=10)
    with pytest.raises(NotFittedError):
        PatchExperts().responses(np.zeros((1, 19, 19, 9), np.float32))
