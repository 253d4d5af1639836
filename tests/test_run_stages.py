"""The detection stages of frog run against independent truth: ROI placement against
row_of_person, support shares against counting, block-grid scores against OpenCV's own
per-window HOG, mean-shift NMS on synthetic clusters, frame numbers and timestamps."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from frogcli.errors import ConfigError
from frogcli.features.hog import HogFeatures, HogParams, WindowConvention
from frogcli.features.scan import BlockGrid, LinearWindowScorer, level_image
from frogcli.features.support import (
    SupportConfig,
    VerifyConfig,
    box_shares,
    disparity_bounds,
    extent_shares,
    support_integrals,
)
from frogcli.features.windows import PyramidLevel, dense_hog
from frogcli.geometry.ground import GroundCamera
from frogcli.geometry.rois import RoiConfig, ground_rois, person_box, window_of_box
from frogcli.io.frames import _numbers, image_frames, timestamp_from_name
from frogcli.pipelines.nms import NmsConfig, mean_shift_nms
from frogcli.synth.ground import FloorScene, true_plane

CAMERA = GroundCamera(500.0, 320.0, 240.0, 0.2, 640, 480)


def _image(shape: tuple[int, int], seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return cv2.GaussianBlur((rng.random((*shape, 3)) * 255).astype(np.uint8), (3, 3), 0)


@pytest.fixture(scope="module")
def plane():
    return true_plane(FloorScene(height_m=1.2, pitch_deg=6.0, roll_deg=3.0), CAMERA)


@pytest.fixture(scope="module")
def grid(plane):
    return ground_rois(plane, (640, 480), RoiConfig(depths=12, heights=5))


def test_roi_boxes_follow_row_of_person(plane, grid):
    """Every ROI's support box has its feet and head where row_of_person puts a person of
    one of the grid's heights at the ROI's depth (roll 3°: the rows change with x)."""
    cam = plane.camera
    rows = np.random.default_rng(0).choice(len(grid.roi_box), 200, replace=False)
    for i in rows:
        x, y, w, h = grid.roi_box[i]
        z = grid.depths_m[grid.roi_depth[i]]
        x_m = (x + w / 2 - cam.cx) * z / cam.focal_px
        foot, head = plane.row_of_person(grid.heights_m, np.full(grid.heights_m.size, z), x_m)
        # merged heights average their boxes: the box lies within the heights' span
        assert foot.min() - 1e-6 <= y + h <= foot.max() + 1e-6
        assert head.min() - 1e-6 <= y <= head.max() + 1e-6


def test_roi_windows_are_on_the_block_grid_and_hold_the_person(plane, grid):
    """A window is model-size in its level, on the 8 px grid, and its person box (3/4 of the
    height, centred) is within a level step and a grid cell of the ROI's box."""
    assert np.all(grid.window_x0 % 8 == 0) and np.all(grid.window_y0 % 8 == 0)
    boxes = grid.window_boxes(grid.roi_window)
    inner = person_box(boxes, grid.window, 0.41)
    roi = grid.roi_box
    step = RoiConfig().scale_step
    ratio = inner[:, 3] / roi[:, 3]
    assert np.all((ratio > 1 / step ** 1.5) & (ratio < step ** 1.5))
    s = grid.scales[grid.window_level[grid.roi_window]]
    bottom_error = np.abs((inner[:, 1] + inner[:, 3]) - (roi[:, 1] + roi[:, 3]))
    assert np.all(bottom_error <= 4 * s + 0.1 * roi[:, 3])
    assert np.abs((inner[:, 0] + inner[:, 2] / 2) - (roi[:, 0] + roi[:, 2] / 2)).max() <= \
        (4 * s).max()


def test_roi_windows_reach_past_the_sides_by_max_outside_x(plane):
    """People walking in or out at the sides: windows may leave the image left and right by
    up to max_outside_x of their width (padded), and by nothing with 0."""
    inside = ground_rois(plane, (640, 480), RoiConfig(depths=12, heights=5, max_outside_x=0))
    sides = ground_rois(plane, (640, 480), RoiConfig(depths=12, heights=5, max_outside_x=0.5))
    for grid, reach in ((inside, 0), (sides, 24)):
        s = grid.scales[grid.window_level]
        right = (640 / s - grid.window_x0 - grid.window.width)
        assert grid.window_x0.min() == -reach and right.min() >= -reach - 1e-9
        assert (right < 0).any() == (reach > 0)
    assert (sides.window_x0 < 0).any() and sides.n_windows > inside.n_windows


def test_window_of_box_inverts_person_box():
    window = WindowConvention()
    windows = np.array([[10.0, 20.0, 48.0, 96.0], [-5.0, 3.5, 100.0, 200.0]])
    np.testing.assert_allclose(window_of_box(person_box(windows, window, 0.5), window),
                               windows)


def test_rois_of_another_camera_fail(plane):
    far = RoiConfig(depth_min_m=200.0, depth_max_m=300.0, depths=3)
    with pytest.raises(ConfigError, match="no region of interest"):
        ground_rois(plane, (64, 48), far)


def test_support_shares_count_pixels():
    """Shares from the integral images equal a direct count of the level's pixels."""
    rng = np.random.default_rng(1)
    disparity = rng.uniform(0, 40, (120, 160)).astype(np.float32)
    disparity[rng.random(disparity.shape) < 0.1] = np.inf
    low, high = np.array([5.0, 10.0, 20.0]), np.array([8.0, 16.0, 35.0])
    integrals = support_integrals(disparity, low, high, downscale=2)
    boxes = np.array([[10.0, 10.0, 40.0, 60.0], [100.0, 30.0, 30.0, 50.0],
                      [150.0, 100.0, 40.0, 40.0]])
    levels = np.array([0, 1, 2])
    shares = box_shares(integrals, levels, boxes, 2, inner_width=1.0)
    small = disparity[::2, ::2]
    for (x, y, w, h), k, share in zip(boxes, levels, shares, strict=True):
        x0, y0 = round(x / 2), round(y / 2)
        x1, y1 = min(round((x + w) / 2), 80), min(round((y + h) / 2), 60)
        patch = small[y0:y1, x0:x1]
        expected = np.mean((patch >= low[k]) & (patch <= high[k]))
        assert share == pytest.approx(expected)


def test_disparity_bounds_cover_the_body():
    cfg = SupportConfig(tolerance_px=1.0, body_depth_m=0.5)
    low, high = disparity_bounds(np.array([5.0]), 500.0, 0.2, cfg)
    assert low[0] == pytest.approx(100.0 / 5.5 - 1.0)
    assert high[0] == pytest.approx(100.0 / 4.5 + 1.0)


def test_extent_check_sees_poles_and_missing_heads():
    """A person-sized block passes; a pole continuing above the box fails the band above;
    a box whose top is background fails the head band."""
    d = np.zeros((200, 200), np.float32)
    d[50:150, 40:60] = 20.0          # a person: 100 px tall, its box 50..150
    d[0:150, 140:160] = 20.0         # a pole reaching the image top
    boxes = np.array([[30.0, 50.0, 40.0, 100.0], [130.0, 50.0, 40.0, 100.0],
                      [30.0, 20.0, 40.0, 130.0]])
    low, high = np.full(3, 19.0), np.full(3, 21.0)
    head, above = extent_shares(d, boxes, low, high, VerifyConfig())
    assert head[0] > 0.9 and above[0] < 0.1
    assert above[1] > 0.9
    assert head[2] < 0.1
    # Holes are no evidence: a head band mostly without disparity (the head hidden from the
    # right camera) is not judged, one with a few valid pixels is judged on those.
    holes = d.copy()
    holes[50:65, :] = np.nan
    head, _ = extent_shares(holes, boxes[:1], low[:1], high[:1], VerifyConfig())
    assert np.isnan(head[0])
    holes[50:65, 40:60:2] = 20.0     # half the band's columns valid, all at the depth
    head, _ = extent_shares(holes, boxes[:1], low[:1], high[:1], VerifyConfig(min_valid=0.2))
    assert head[0] == pytest.approx(1.0)


def test_block_grid_scores_equal_opencv_per_window_hog():
    """The level's block grid gives OpenCV's window descriptors exactly (its dense compute
    is the reference), and the linear scores of gathered and dense paths agree."""
    window, params = WindowConvention(), HogParams()
    image = _image((200, 300))
    features = HogFeatures(window, params)
    nx, ny = (300 - 48) // 8 + 1, (200 - 96) // 8 + 1
    reference = dense_hog(PyramidLevel(image, 1.0, np.zeros((nx * ny, 2))), features, 8)
    grid = BlockGrid(image, params)
    bx, by = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    desc = grid.descriptors(bx.ravel(), by.ravel(), (5, 11))
    np.testing.assert_array_equal(desc, reference)
    w = np.random.default_rng(2).normal(size=1980)
    scorer = LinearWindowScorer(w, 0.5, window, params)
    expected = reference @ w + 0.5
    dense = scorer.score_map(grid)[bx.ravel(), by.ravel()]
    np.testing.assert_allclose(dense, expected, rtol=1e-4, atol=1e-3)
    few = scorer.score(grid, np.array([0, 3, 20]), np.array([0, 7, 2]))
    np.testing.assert_allclose(few, [expected[0], expected[7 * nx + 3],
                                     expected[2 * nx + 20]], rtol=1e-4, atol=1e-3)


def test_level_image_pads_and_scales():
    image = _image((100, 120))
    part = level_image(image, 2.0, 10, -8, 40, 30)
    assert part.shape == (38, 30, 3)
    np.testing.assert_array_equal(part[0], part[7])  # rows above the image replicate
    same = level_image(image, 1.0, 0, 0, 120, 100)
    np.testing.assert_array_equal(same, image)


def test_mean_shift_nms_finds_the_clusters():
    """Three jittered clusters of windows at different scales give three modes near their
    centres, each with its members' largest probability; a lone weak window drops out."""
    rng = np.random.default_rng(3)
    truth = [(100.0, 200.0, 1.0), (300.0, 180.0, 2.0), (330.0, 400.0, 3.0)]
    centres, scales, probs = [], [], []
    for x, y, s in truth:
        for _ in range(15):
            centres.append((x + rng.normal(0, 2 * s), y + rng.normal(0, 3 * s)))
            scales.append(s * np.exp(rng.normal(0, 0.05)))
            probs.append(rng.uniform(0.6, 0.9))
    probs[7] = 0.99
    centres.append((600.0, 50.0))
    scales.append(1.0)
    probs.append(0.3)
    result = mean_shift_nms(np.array(centres), np.array(scales), np.array(probs),
                            NmsConfig(min_probability=0.5))
    assert len(result.probability) == 3
    assert result.probability[0] == pytest.approx(0.99)
    assert result.members[-1] == -1
    for x, y, s in truth:
        k = np.argmin(np.hypot(result.centres[:, 0] - x, result.centres[:, 1] - y))
        assert np.hypot(*(result.centres[k] - (x, y))) < 3 * s
        assert result.scales[k] == pytest.approx(s, rel=0.1)
    # every member of a cluster points at one mode
    assert len(set(result.members[:15])) == 1


def test_nms_of_nothing():
    result = mean_shift_nms(np.zeros((0, 2)), np.zeros(0), np.zeros(0))
    assert result.centres.shape == (0, 2) and result.members.shape == (0,)


@pytest.mark.parametrize(("stem", "expected"), [
    ("000001", None), ("frame_12.345", 12.345), ("left_1699999999250", 1699999999.25),
    ("1699999999.500", 1699999999.5), ("img_1699999999123456789", 1699999999.123456789),
])
def test_timestamps_from_names(stem, expected):
    got = timestamp_from_name(stem)
    assert got == (pytest.approx(expected) if expected is not None else None)


def test_frame_numbers_come_from_names(tmp_path):
    """MOTChallenge names give their numbers (a missing file keeps the others' numbers);
    names without increasing numbers fall back to the position."""
    assert _numbers(["000001", "000002", "000004"]) == [1, 2, 4]
    assert _numbers(["b", "a"]) is None
    folder = tmp_path / "img1"
    folder.mkdir()
    for n in (1, 2, 4):
        cv2.imwrite(str(folder / f"{n:06d}.jpg"), np.zeros((8, 8, 3), np.uint8))
    (tmp_path / "seqinfo.ini").write_text("[Sequence]\nframeRate=25\n")
    refs = image_frames(tmp_path, rate=10.0)
    assert [r.number for r in refs] == [1, 2, 4]
    assert [r.index for r in refs] == [0, 1, 2]
    assert refs[2].timestamp == pytest.approx(2 / 25)


def test_run_yaml_documents_the_defaults():
    """configs/run.yaml lists the defaults of RunConfig; it must not drift from the code."""
    from frogcli.config import load_config
    from frogcli.pipelines.run import RunConfig

    assert load_config(RunConfig, "run") == RunConfig()


def test_nms_drops_a_part_scored_as_a_smaller_person():
    """A strong person window and a weaker, half-size window on its legs: the legs go; the
    same small window beside the person stays."""
    centres = np.array([[100.0, 200.0], [100.0, 240.0], [200.0, 240.0]])
    scales = np.array([2.0, 1.0, 1.0])
    probs = np.array([0.99, 0.8, 0.8])
    result = mean_shift_nms(centres, scales, probs, NmsConfig(max_inside=0.7))
    assert len(result.probability) == 2
    assert result.members[1] == -1 and result.members[2] >= 0
    keep_all = mean_shift_nms(centres, scales, probs, NmsConfig(max_inside=1.0))
    assert len(keep_all.probability) == 3


def test_head_ratio_tells_a_person_from_a_column():
    """A head narrower than the shoulders gives a small ratio; a column as wide at the top as
    at the shoulders gives ~1."""
    from frogcli.features.support import head_ratios

    d = np.zeros((200, 200), np.float32)
    d[50:62, 45:55] = 20.0    # head: 10 px wide
    d[62:150, 35:65] = 20.0   # shoulders and body: 30 px wide
    d[50:150, 135:165] = 20.0  # column: 30 px wide everywhere
    boxes = np.array([[30.0, 50.0, 40.0, 100.0], [130.0, 50.0, 40.0, 100.0]])
    ratio = head_ratios(d, boxes, np.full(2, 19.0), np.full(2, 21.0))
    assert ratio[0] == pytest.approx(10 / 30, abs=0.05)
    assert ratio[1] == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize("ground", [(0.0, 8.0), (3.0, 6.0), (-4.0, 12.0)])
@pytest.mark.parametrize("angle", [0.0, 45.0, 90.0, 180.0, 270.0, 315.0])
def test_heading_orientation_inverts_facing_vector(ground, angle):
    from frogcli.pipelines.annotate import facing_vector
    from frogcli.pipelines.run import heading_orientation_deg

    got = heading_orientation_deg(np.array(ground), 1.3 * facing_vector(np.array(ground), angle))
    assert min(abs(got - angle), 360 - abs(got - angle)) < 1e-6


def test_motion_sharpens_the_pdf_towards_the_walking_direction():
    from frogcli.models.experts import wrapped_gaussian_pdf
    from frogcli.pipelines.run import with_motion

    # front and back equally likely by appearance; walking away decides for the back
    pdf = wrapped_gaussian_pdf(np.array([[0.5, 0.0, 0.5, 0.0]]))[0]
    fused = with_motion(pdf, 180.0, 2.0)
    assert fused.sum() == pytest.approx(1.0)
    assert int(np.argmax(fused)) == 180
    np.testing.assert_allclose(with_motion(pdf, 180.0, 0.0), pdf)
    # a confident wrong "front" (weights 0.97 / 0.01 / 0.01 / 0.01) beats a walking direction
    # of kappa 2 at full trust (the product peaks between them), not at trust 0.6
    sure = wrapped_gaussian_pdf(np.array([[0.97, 0.01, 0.01, 0.01]]))[0]
    believed = int(np.argmax(with_motion(sure, 180.0, 2.0)))
    assert min(believed, 360 - believed) < 90
    assert int(np.argmax(with_motion(sure, 180.0, 2.0, trust=0.6))) == 180
    np.testing.assert_allclose(with_motion(sure, 180.0, 0.0, trust=0.0), np.full(360, 1 / 360))
