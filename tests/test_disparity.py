"""Disparity: PFM files, the fill against its reference, both methods on synthetic pairs with
exact disparity, the config file, and the Aloe target on the shared data."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
import yaml

from frogcli.config import config_to_dict, default_config_path
from frogcli.errors import ConfigError, DataError
from frogcli.geometry.disparity import (
    DisparityConfig,
    compute_disparity,
    extrapolate_left_border,
    fill_background,
    fill_background_reference,
    round_disparity_range,
    smooth_filled,
)
from frogcli.geometry.ground import GroundCamera
from frogcli.io.pfm import read_pfm, write_pfm
from frogcli.synth.ground import FloorScene, render_pair

CAMERA = GroundCamera(300.0, 160.0, 120.0, 0.1, 320, 240)


@pytest.fixture(scope="module")
def synthetic_pair() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return render_pair(FloorScene(), CAMERA, seed=3)


def bad(estimate: np.ndarray, truth: np.ndarray, threshold: float) -> float:
    known = np.isfinite(truth)
    err = np.where(np.isfinite(estimate), np.abs(estimate - np.where(known, truth, 0)), np.inf)
    return float(np.mean(err[known] > threshold))


@pytest.mark.parametrize("shape", [(7, 5), (4, 6, 3)])
def test_pfm_round_trip(tmp_path: Path, shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(0)
    image = rng.normal(size=shape).astype(np.float32)
    image[0, 0] = np.inf
    write_pfm(tmp_path / "a.pfm", image)
    back = read_pfm(tmp_path / "a.pfm")
    assert back.dtype == np.float32 and back.shape == shape
    np.testing.assert_array_equal(back, image)


def test_pfm_is_bottom_row_first_little_endian(tmp_path: Path) -> None:
    image = np.arange(6, dtype=np.float32).reshape(2, 3)
    write_pfm(tmp_path / "a.pfm", image)
    data = (tmp_path / "a.pfm").read_bytes()
    assert data.startswith(b"Pf\n3 2\n-1\n")
    first = struct.unpack("<f", data[len(b"Pf\n3 2\n-1\n"):][:4])[0]
    assert first == 3.0  # the bottom row (3, 4, 5) comes first


def test_pfm_big_endian_and_bad_files(tmp_path: Path) -> None:
    image = np.array([[1.5, 2.5], [3.5, np.inf]], np.float32)
    (tmp_path / "b.pfm").write_bytes(b"Pf\n2 2\n1.0\n" + image[::-1].astype(">f4").tobytes())
    np.testing.assert_array_equal(read_pfm(tmp_path / "b.pfm"), image)
    (tmp_path / "c.pfm").write_bytes(b"P6\n2 2\n255\n" + bytes(12))
    with pytest.raises(DataError, match="not a PFM"):
        read_pfm(tmp_path / "c.pfm")
    (tmp_path / "d.pfm").write_bytes(b"Pf\n4 4\n-1\n" + bytes(8))
    with pytest.raises(DataError, match="truncated"):
        read_pfm(tmp_path / "d.pfm")
    with pytest.raises(DataError, match="does not exist"):
        read_pfm(tmp_path / "none.pfm")


def test_fill_matches_reference() -> None:
    rng = np.random.default_rng(1)
    disp = rng.uniform(1, 50, (12, 40)).astype(np.float32)
    disp[rng.random(disp.shape) < 0.4] = np.inf
    disp[3] = np.inf
    disp[5, :10] = np.nan
    fast = fill_background(disp)
    np.testing.assert_array_equal(fast, fill_background_reference(disp))
    assert np.isinf(fast[3]).all()
    assert np.isfinite(fast[5]).all()


def test_fill_takes_background_side() -> None:
    row = np.array([[10, 10, np.inf, np.inf, 30, 30]], np.float32)
    np.testing.assert_array_equal(fill_background(row), [[10, 10, 10, 10, 30, 30]])
    edge = np.array([[np.inf, np.inf, 20, 5]], np.float32)
    np.testing.assert_array_equal(fill_background(edge), [[20, 20, 20, 5]])


def test_methods_on_synthetic_pair(synthetic_pair) -> None:
    left, right, truth = synthetic_pair
    config = DisparityConfig(max_disparity=48)
    ours = compute_disparity(left, right, config)
    peer = compute_disparity(left, right, DisparityConfig(method="sgbm", max_disparity=48))
    assert ours.shape == truth.shape and ours.dtype == np.float32
    assert bad(ours, truth, 2) < 0.03
    assert np.isfinite(ours).all()
    assert bad(ours, truth, 2) < bad(peer, truth, 2)
    assert np.isinf(peer[:, :40]).all()  # OpenCV leaves the left border empty
    half = compute_disparity(left, right, DisparityConfig(max_disparity=48, frog=type(
        config.frog)(downscale=2)))
    assert half.shape == truth.shape
    assert bad(half, truth, 2) < 0.12
    fast = compute_disparity(left, right, DisparityConfig(method="frog-fast", max_disparity=48))
    np.testing.assert_array_equal(fast, half)


def test_left_border_extrapolation() -> None:
    x = np.arange(60, dtype=np.float32)
    disp = np.vstack([40 - 0.1 * x, 30 + 0 * x, np.where(x % 2, 20.0, 35.0)]).astype(np.float32)
    disp[:, :12] = np.inf
    out = extrapolate_left_border(disp, 16)
    np.testing.assert_allclose(out[0, :12], 40 - 0.1 * x[:12], atol=1e-4)  # the slope holds
    np.testing.assert_allclose(out[1, :12], 30, atol=1e-4)
    assert np.isinf(out[2, :12]).all()  # no line fits: left to the plain fill
    np.testing.assert_array_equal(out[:, 12:], disp[:, 12:])


def test_noise_and_gain_between_views(synthetic_pair) -> None:
    left, right, truth = synthetic_pair
    rng = np.random.default_rng(2)
    noisy_l = np.clip(left + rng.normal(0, 6, left.shape), 0, 255).astype(np.uint8)
    noisy_r = np.clip(0.85 * right + rng.normal(0, 6, right.shape) + 10, 0, 255).astype(
        np.uint8)
    ours = compute_disparity(noisy_l, noisy_r, DisparityConfig(max_disparity=48))
    peer = compute_disparity(noisy_l, noisy_r, DisparityConfig(method="sgbm", max_disparity=48))
    assert bad(ours, truth, 2) < 0.06
    assert bad(ours, truth, 2) < 0.5 * bad(peer, truth, 2)


def test_smooth_filled_keeps_matched_pixels() -> None:
    rng = np.random.default_rng(4)
    disp = np.where(np.arange(40)[None, :] < 20, 10.0, 30.0) * np.ones((40, 1))
    filled = rng.random(disp.shape) < 0.3
    disp = np.where(filled, rng.uniform(0, 60, disp.shape), disp).astype(np.float32)
    out = smooth_filled(disp, filled, 9, 64)
    np.testing.assert_array_equal(out[~filled], disp[~filled])
    inner = filled.copy()
    inner[:, 15:25] = False  # near the step the median may take either side
    expected = np.where(np.arange(40)[None, :] < 20, 10.0, 30.0) * np.ones((40, 1))
    assert np.abs(out[inner] - expected[inner]).max() <= 64 / 255


def test_colour_input_and_bad_input(synthetic_pair) -> None:
    left, right, _truth = synthetic_pair
    bgr = np.repeat(left[..., None], 3, axis=2), np.repeat(right[..., None], 3, axis=2)
    grey = compute_disparity(left, right, DisparityConfig(max_disparity=48))
    np.testing.assert_array_equal(compute_disparity(*bgr, DisparityConfig(max_disparity=48)),
                                  grey)
    with pytest.raises(DataError, match="left image is 320x240 but right is 160x240"):
        compute_disparity(left, right[:, :160])
    with pytest.raises(ConfigError, match="unknown"):
        compute_disparity(left, right, DisparityConfig(method="elas"))


def test_round_disparity_range() -> None:
    assert [round_disparity_range(x) for x in (1, 16, 17, 211, 224.5)] == [16, 16, 32, 224, 240]


def test_shipped_yaml_equals_dataclass_defaults() -> None:
    shipped = yaml.safe_load(default_config_path("disparity").read_text())
    assert shipped == config_to_dict(DisparityConfig())


@pytest.mark.shared_data
def test_aloe_target(shared_data: Path) -> None:
    from frogcli.evaluation.stereo import evaluate_scene, find_scene

    scene = find_scene(shared_data / "stereo" / "aloe")
    assert scene is not None and scene.name == "aloe"
    summary, _estimates, _gt = evaluate_scene(scene, ["frog", "sgbm"], DisparityConfig())
    rows = {r["method"]: r for r in summary["methods"]}
    assert summary["max_disparity"] == 224
    assert rows["frog"]["bad2"] <= 0.08
    assert rows["sgbm"]["bad2"] > 0.25  # the issue measured 29.7 %
    assert rows["frog"]["invalid"] == 0.0


def test_motorcycle_second_real_scene() -> None:
    """Middlebury 2014 Motorcycle as scikit-image bundles it: a scene not used for tuning."""
    data = pytest.importorskip("skimage.data")
    try:
        left, right, disp = data.stereo_motorcycle()
    except Exception as exc:  # not bundled and no network
        pytest.skip(f"scikit-image's stereo_motorcycle unavailable: {exc}")
    truth = np.where(np.isfinite(disp) & (disp > 0), disp, np.inf).astype(np.float32)
    n = round_disparity_range(np.max(truth[np.isfinite(truth)]))
    ours = compute_disparity(left, right, DisparityConfig(max_disparity=n))
    peer = compute_disparity(left, right, DisparityConfig(method="sgbm", max_disparity=n))
    assert bad(ours, truth, 2) <= 0.09
    assert bad(peer, truth, 2) > 0.15


@pytest.mark.slow
@pytest.mark.shared_data
def test_aloe_time_ratio(shared_data: Path) -> None:
    """frog at most 2x OpenCV SGBM-3way on Aloe, same range, one thread, interleaved runs."""
    import time

    import cv2

    from frogcli.evaluation.stereo import find_scene
    from frogcli.io.images import read_image

    scene = find_scene(shared_data / "stereo" / "aloe")
    assert scene is not None
    left, right = read_image(scene.left), read_image(scene.right)
    configs = {m: DisparityConfig(method=m, max_disparity=224) for m in ("frog", "sgbm")}
    times: dict[str, list[float]] = {m: [] for m in configs}
    previous = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        for _ in range(3):
            for method, config in configs.items():
                start = time.perf_counter()
                compute_disparity(left, right, config)
                times[method].append(time.perf_counter() - start)
    finally:
        cv2.setNumThreads(previous)
    assert np.median(times["frog"]) <= 2.0 * np.median(times["sgbm"])
