"""Depth features against brute force, information gains on hand-made splits, the forest's
training, artefact and determinism, the renderer, and a small forest that beats the mean."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from frogcli.errors import ArtefactError, ConfigError, DataError, NotFittedError
from frogcli.features.depth import (
    Integrals,
    integral_images,
    random_rects,
    rect_means,
    rect_pair_values,
)
from frogcli.io.artefacts import Artefact, write_artefact
from frogcli.io.biwi import KINECT, angles_to_rotation
from frogcli.models.headpose import (
    MEAN_SCALE,
    ForestConfig,
    HeadPoseForest,
    concat_patches,
    objective,
    rect_pool,
    regression_entropy,
    sample_patches,
    split_gains,
)
from frogcli.pipelines.headpose import (
    HeadPoseConfig,
    PatchConfig,
    TrainHeadPoseConfig,
    evaluate_renders,
    find_heads,
    synthetic_patches,
)
from frogcli.synth.depth_heads import (
    DepthHeadsConfig,
    Mesh,
    default_template_path,
    rasterise,
    render_frame,
)


def _brute_mean(img: np.ndarray, y0: int, x0: int, rect) -> float:
    x, y, w, h = rect
    window = img[y0 + y:y0 + y + h, x0 + x:x0 + x + w]
    valid = window[window > 0]
    return float(valid.mean()) if valid.size else 0.0


def test_rectangle_means_against_brute_force() -> None:
    rng = np.random.default_rng(3)
    img = rng.integers(500, 1300, size=(60, 70)).astype(np.float64)
    img[rng.random(img.shape) < 0.3] = 0
    img[10:25, 5:30] = 0      # a rectangle may be all holes: mean 0
    integ = integral_images(img)
    n = 200
    rects = np.concatenate([rng.integers(0, 12, (n, 2)), rng.integers(1, 14, (n, 2)),
                            rng.integers(0, 12, (n, 2)), rng.integers(1, 14, (n, 2))], 1)
    y0 = rng.integers(0, 30, n)
    x0 = rng.integers(0, 40, n)
    brute = np.array([1000 * (_brute_mean(img, a, b, r[:4]) - _brute_mean(img, a, b, r[4:]))
                      for a, b, r in zip(y0, x0, rects, strict=True)])
    ours = rect_pair_values(integ, np.zeros(n, np.int64), y0, x0, rects)
    np.testing.assert_allclose(ours, brute, rtol=1e-12, atol=1e-6)
    # the training path: the mean of every pool rectangle at every patch corner
    pool = random_rects(rng, 40, 30, 14)
    assert pool[:, 2:].min() >= 1 and (pool[:, :2] + pool[:, 2:]).max() <= 30
    means = rect_means(integ, y0[:20], x0[:20], pool)
    expect = np.array([[_brute_mean(img, a, b, r) for r in pool]
                       for a, b in zip(y0[:20], x0[:20], strict=True)])
    np.testing.assert_allclose(means, expect, rtol=1e-12, atol=1e-9)


def test_training_patches_hold_the_pool_means_of_the_inference_tests() -> None:
    """A training patch's pair values are the inference test values within 1/16 mm."""
    rng = np.random.default_rng(8)
    depth = rng.integers(600, 1500, size=(120, 160)).astype(np.uint16)
    depth[rng.random(depth.shape) < 0.2] = 0
    cfg = ForestConfig(patch=40, max_rect=20, pool=64, seed=3)
    pool = rect_pool(cfg)
    np.testing.assert_array_equal(pool, rect_pool(cfg))            # seeded
    assert not np.array_equal(pool, rect_pool(dataclasses.replace(cfg, seed=4)))
    mask = np.zeros(depth.shape, bool)
    mask[40:80, 60:100] = True
    patches = sample_patches(depth, 500, 500, 80, 60, np.array([0, 0, 1000.0]),
                             np.array([1.0, 2.0, 3.0]), mask, rng, 10, 10, pool, patch=40)
    assert len(patches) == 20 and patches.is_head.sum() == 10
    assert patches.means.dtype == np.uint16 and patches.offsets.dtype == np.float32
    # the corners of the patches, from their centres' offsets (fx = 500, cx = 80, z = 1000)
    zc = 1000.0 - patches.offsets[:, 2]
    u = np.rint((0.0 - patches.offsets[:, 0]) * 500 / zc + 80).astype(int) - 20
    v = np.rint((0.0 - patches.offsets[:, 1]) * 500 / zc + 60).astype(int) - 20
    pairs = np.concatenate([pool[:10], pool[10:20]], axis=1)
    exact = rect_pair_values(integral_images(depth.astype(np.float64)), np.zeros((20, 1), int),
                             v[:, None], u[:, None], pairs[None])
    stored = 1000.0 / MEAN_SCALE * (patches.means[:, :10].astype(float)
                                    - patches.means[:, 10:20])
    np.testing.assert_allclose(stored, exact, atol=1000.0 / MEAN_SCALE)
    other = dataclasses.replace(patches, rects=rect_pool(dataclasses.replace(cfg, seed=4)))
    with pytest.raises(DataError, match="different test pools"):
        concat_patches([patches, other])


def test_classification_gain_on_hand_made_splits() -> None:
    is_head = np.array([1, 1, 1, 1, 0, 0, 0, 0], bool)
    labels = np.zeros((8, 6))
    perfect = is_head[:, None].copy()
    useless = np.array([1, 0, 1, 0, 1, 0, 1, 0], bool)[:, None]
    lopsided = np.array([1, 0, 0, 0, 0, 0, 0, 0], bool)[:, None]  # 1 head right, 7 left
    u_c, _ = split_gains(np.hstack([perfect, useless, lopsided]), is_head, labels)
    left = 3 / 7
    h_left = -(left * np.log(left) + (1 - left) * np.log(1 - left))
    np.testing.assert_allclose(u_c, [np.log(2), 0.0, np.log(2) - 7 / 8 * h_left], atol=1e-12)
    u_c, u_r = split_gains(np.ones((8, 1), bool), is_head, labels)
    assert u_c[0] == -np.inf and u_r[0] == -np.inf  # an empty side


def test_regression_gain_on_hand_made_splits() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal([0, 0, 50, 0, 0, 0], 3, size=(20, 6))
    b = rng.normal([40, -30, 80, 30, 20, -10], 3, size=(20, 6))
    labels = np.vstack([a, b])
    is_head = np.ones(40, bool)
    apart = np.r_[np.zeros(20, bool), np.ones(20, bool)][:, None]
    mixed = (np.arange(40) % 2 == 0)[:, None]

    def entropy(x: np.ndarray) -> float:
        e = 0.0
        for block in (x[:, :3], x[:, 3:]):
            cov = np.cov(block.T, bias=True) + np.eye(3)
            e += np.log(np.linalg.det(cov))
        return e

    _, u_r = split_gains(np.hstack([apart, mixed]), is_head, labels)
    expect = entropy(labels) - 0.5 * entropy(a) - 0.5 * entropy(b)
    assert u_r[0] == pytest.approx(expect, rel=1e-4)
    assert u_r[0] > 5 and abs(u_r[1]) < 1.0  # separating the poses gains, mixing does not
    # the entropy helper itself
    n = np.array([20.0])
    s1 = a.sum(0)[None]
    s2 = (a.T @ a)[None]
    assert regression_entropy(n, s1, s2)[0] == pytest.approx(entropy(a), rel=1e-6)


def test_weightings() -> None:
    u_c, u_r = np.array([0.5, 0.1]), np.array([1.0, 4.0])
    lin = ForestConfig(weighting="linear", alpha=1.0, t_p=0.8)
    np.testing.assert_allclose(objective(u_c, u_r, 0.5, 3, lin), u_c)          # p < t_p
    np.testing.assert_allclose(objective(u_c, u_r, 0.9, 3, lin), u_c + 0.1 * u_r)
    exp = ForestConfig(weighting="exponential", lam=2.0)
    np.testing.assert_allclose(objective(u_c, u_r, 0.5, 0, exp), u_c)
    np.testing.assert_allclose(objective(u_c, u_r, 0.5, 4, exp),
                               u_c + (1 - np.exp(-2.0)) * u_r)
    inter = ForestConfig(weighting="interleaved")
    np.testing.assert_allclose(objective(u_c, u_r, 0.5, 1, inter, True), u_r)
    np.testing.assert_allclose(objective(u_c, u_r, 0.5, 1, inter, False), u_c)


def _cube_mesh(size: float) -> Mesh:
    s = size / 2
    v = np.array([[x, y, z] for x in (-s, s) for y in (-s, s) for z in (-s, s)])
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return Mesh(v, f)


def test_rasteriser_depth_and_footprint() -> None:
    """A 100 mm cube facing the camera at 1 m: its front face at 950 mm, 57.6 px wide."""
    cube = _cube_mesh(100.0)
    zbuf = np.full((KINECT.height, KINECT.width), np.inf)
    won = rasterise(cube.vertices + np.array([0, 0, 1000.0]), cube.faces, KINECT, zbuf)
    front = zbuf[np.isfinite(zbuf)]
    np.testing.assert_allclose(front, 950.0, atol=1e-6)
    width = won[240].sum()
    assert abs(width - KINECT.fx * 100 / 950) <= 1.0


@pytest.fixture(scope="module")
def template() -> Mesh:
    from frogcli.synth.depth_heads import read_obj

    path = default_template_path()
    if not path.is_file():
        pytest.skip(f"the Biwi template {path} is absent (set FROG_SHARED_DATA)")
    return read_obj(path)


@pytest.mark.shared_data
def test_render_is_seeded_and_head_lies_at_the_pose(template: Mesh) -> None:
    a = render_frame(template, np.random.default_rng([5, 0]))
    b = render_frame(template, np.random.default_rng([5, 0]))
    np.testing.assert_array_equal(a.depth, b.depth)
    assert a.depth.dtype == np.uint16 and a.depth.shape == (480, 640)
    # the head's pixels are 3-D points within the head's reach of the true centre
    v, u = np.nonzero(a.head_mask & (a.depth > 0))
    z = a.depth[v, u].astype(float)
    pts = np.stack([(u - KINECT.cx) * z / KINECT.fx, (v - KINECT.cy) * z / KINECT.fy, z], 1)
    dist = np.linalg.norm(pts - a.pose.center_mm, axis=1)
    assert dist.max() < 200 and np.median(dist) > 50
    # the nose (template -z) points where the rotation says: the nearest head point lies
    # along R @ (0, 0, -1) from the centre
    nose_dir = angles_to_rotation(*np.radians(a.pose.angles_deg)) @ [0, 0, -1.0]
    toward = (pts - a.pose.center_mm) @ nose_dir
    assert np.percentile(toward, 99) > 35  # the nose tip is 56 mm out in the template


@pytest.mark.shared_data
def test_training_is_deterministic_and_round_trips(template: Mesh, tmp_path: Path) -> None:
    cfg = TrainHeadPoseConfig(forest=ForestConfig(n_trees=3, max_depth=6, n_tests=30,
                                                  n_thresholds=3, pool=256,
                                                  split_samples=200, seed=4))
    patches = synthetic_patches(8, template, cfg, seed=4)
    assert patches.is_head.any() and (~patches.is_head).any()
    np.testing.assert_array_equal(synthetic_patches(8, template, cfg, 4, n_jobs=2).means,
                                  patches.means)                 # rendered in 2 processes
    one = HeadPoseForest(cfg.forest).fit(patches)
    two = HeadPoseForest(cfg.forest).fit(patches, n_jobs=2)       # grown in 2 processes
    names = ("rects_", "threshold_", "left_", "right_", "leaf_", "p_head_", "mean_", "cov_",
             "trace_", "n_samples_", "roots_")
    for name in names:
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name))
    other = HeadPoseForest(dataclasses.replace(cfg.forest, seed=5))
    with pytest.raises(DataError, match="another test pool"):
        other.fit(patches)
    one.save(tmp_path / "f.h5", provenance={"n": 8})
    back = HeadPoseForest.load(tmp_path / "f.h5")
    for name in names:
        np.testing.assert_array_equal(getattr(back, name), getattr(one, name))
    assert back.metadata_["provenance"] == {"n": 8}
    # the tests' rectangles are pool rectangles, inside the patch
    rects = one.rects_[one.left_ >= 0].reshape(-1, 4)
    assert {tuple(r) for r in rects} <= {tuple(r) for r in patches.rects}
    frame = render_frame(template, np.random.default_rng([4, 0]), cfg.synth)
    integ = integral_images(frame.depth.astype(np.float64))
    y0, x0 = np.mgrid[0:400:20, 0:560:20].reshape(2, -1)
    np.testing.assert_array_equal(back.apply(integ, y0, x0), one.apply(integ, y0, x0))


def test_forest_artefact_errors(tmp_path: Path) -> None:
    with pytest.raises(NotFittedError):
        HeadPoseForest().apply(Integrals(np.ones((1, 5, 5)), np.ones((1, 5, 5))),
                               np.zeros(1, int), np.zeros(1, int))
    write_artefact(tmp_path / "other.h5", Artefact(format="stereo-rig", format_version=1))
    with pytest.raises(ArtefactError, match="'stereo-rig' artefact, expected "
                                            "'headpose-forest'"):
        HeadPoseForest.load(tmp_path / "other.h5")
    write_artefact(tmp_path / "new.h5", Artefact(format="headpose-forest", format_version=9))
    with pytest.raises(ArtefactError, match="format version 9"):
        HeadPoseForest.load(tmp_path / "new.h5")
    write_artefact(tmp_path / "old.h5", Artefact(format="headpose-forest", format_version=0))
    with pytest.raises(ArtefactError, match=r"format version 0, this frog .* reads version 2: "
                                            r"retrain with frog train-headpose"):
        HeadPoseForest.load(tmp_path / "old.h5")
    with pytest.raises(DataError, match="no head patch"):
        cfg = ForestConfig(patch=80)
        patches = sample_patches(np.zeros((100, 100), np.uint16), 500, 500, 50, 50,
                                 np.array([0, 0, 900.0]), np.zeros(3), None,
                                 np.random.default_rng(0), 5, 5, rect_pool(cfg))
        HeadPoseForest(cfg).fit(concat_patches([patches]))


def test_find_heads_threshold_and_keep_share() -> None:
    """Votes around two centres: the larger cluster wins; too few votes is no head."""
    rng = np.random.default_rng(1)
    a = np.hstack([rng.normal([0, 0, 900], 3, (150, 3)), rng.normal([10, 20, 0], 1, (150, 3))])
    b = np.hstack([rng.normal([300, 0, 900], 3, (60, 3)), rng.normal(0, 1, (60, 3))])
    votes = np.vstack([b, a])
    traces = np.r_[np.full(60, 100.0), np.linspace(10, 400, 150)]
    # head_threshold 400 x 10 trees / 8² = 62.5 -> 62 votes: the 60-vote cluster is no head
    fanelli = HeadPoseConfig(stride=8, max_heads=2, head_threshold=400)
    heads = find_heads(votes, traces, 10, fanelli)
    assert [h.n_votes for h in heads] == [150]
    np.testing.assert_allclose(heads[0].center_mm, [0, 0, 900], atol=1.5)
    np.testing.assert_allclose(heads[0].angles_deg, [10, 20, 0], atol=0.5)
    low = HeadPoseConfig(stride=8, max_heads=2, head_threshold=300)      # 47 votes
    assert [h.n_votes for h in find_heads(votes, traces, 10, low)] == [150, 60]
    stride4 = HeadPoseConfig(stride=4, head_threshold=400)                  # 250 votes
    assert find_heads(votes, traces, 10, stride4) == []
    kept = find_heads(votes, traces, 10, HeadPoseConfig(keep_share=0.2))
    assert kept[0].n_votes == 150 and np.allclose(kept[0].center_mm, a[:30, :3].mean(0))


def test_precision_weighted_angles() -> None:
    """Sure votes (variance 1 deg²) at yaw 40 and vague ones (900 deg²) at 0: the precision-
    weighted mean stays near 40, the plain mean (floor 0, or a NaN variance as in Fanelli's
    trees) is their average; centres are the plain mean either way."""
    rng = np.random.default_rng(3)
    centres = rng.normal([0, 0, 900], 3, (100, 3))
    angles = np.zeros((100, 3))
    angles[:50, 1] = 40.0
    votes = np.hstack([centres, angles])
    var = np.r_[np.full(50, 1.0), np.full(50, 900.0)][:, None].repeat(3, 1)
    traces = np.full(100, 100.0)
    cfg = HeadPoseConfig(stride=8, head_threshold=10, angle_floor_deg2=16.0)
    (head,) = find_heads(votes, traces, 10, cfg, var)
    w = np.r_[np.full(50, 1 / 17), np.full(50, 1 / 916)]
    assert head.angles_deg[1] == pytest.approx(40 * w[:50].sum() / w.sum())
    assert head.angles_deg[1] > 38
    np.testing.assert_allclose(head.center_mm, centres.mean(0))
    plain = HeadPoseConfig(stride=8, head_threshold=10, angle_floor_deg2=0.0)
    assert find_heads(votes, traces, 10, plain, var)[0].angles_deg[1] == pytest.approx(20)
    var[0, 0] = np.nan
    assert find_heads(votes, traces, 10, cfg, var)[0].angles_deg[1] == pytest.approx(20)
    with pytest.raises(ConfigError):
        HeadPoseConfig(angle_floor_deg2=-1).check()


@pytest.mark.shared_data
def test_small_forest_beats_the_mean_pose(template: Mesh) -> None:
    """Trained in seconds on 40 renders (30 + 30 patches each), scored on 10 others."""
    synth = DepthHeadsConfig(yaw_deg=45, pitch_deg=30, roll_deg=20, distance_m=(0.8, 1.2))
    cfg = TrainHeadPoseConfig(forest=ForestConfig(n_trees=3, max_depth=12, n_tests=60,
                                                  n_thresholds=4, seed=2),
                              patches=PatchConfig(n_head=30, n_other=30), synth=synth)
    patches = synthetic_patches(40, template, cfg, seed=2)
    forest = HeadPoseForest(cfg.forest).fit(patches)
    inference = HeadPoseConfig(stride=6, head_threshold=100)
    scores = evaluate_renders(forest, template, 10, 77, synth, inference)
    assert scores["detection_rate"] >= 0.8
    # predicting the training set's mean pose on the same frames
    mean_pose = patches.angles[patches.is_head].mean(0)
    truth = [render_frame(template, np.random.default_rng([77, i]), synth).pose.angles_deg
             for i in range(10)]
    baseline = np.abs(np.array(truth) - mean_pose).mean(0)
    ours = np.array([scores["pitch_mae"], scores["yaw_mae"], scores["roll_mae"]])
    assert ours.sum() < 0.85 * baseline.sum(), (ours, baseline)
    assert scores["center_mae_mm"] < 35


def test_shipped_yaml_equals_dataclass_defaults() -> None:
    """configs/headpose.yaml documents the defaults; it must not drift from the code."""
    from frogcli.config import config_to_dict, default_config_path

    shipped = yaml.safe_load(default_config_path("headpose").read_text())
    assert shipped == config_to_dict(TrainHeadPoseConfig())


@pytest.mark.shared_data
def test_mirrored_frame_matches_a_render_at_the_mirrored_pose(template: Mesh) -> None:
    """Training doubles the poses with mirrored frames: their truth must be the pose the
    mirrored head is really at (the template is nearly symmetric)."""
    from frogcli.io.biwi import HeadPose
    from frogcli.pipelines.headpose import mirror_frame

    plain = DepthHeadsConfig(clutter=(0, 0), torso=False, deform=0.0, head_scale=(1, 1),
                             blob_holes=0.0, noise_mm_at_1m=0.0, quantise=False)
    frame = render_frame(template, np.random.default_rng([3, 1]), plain)
    depth, mask, centre, angles = mirror_frame(frame.depth, frame.head_mask,
                                               frame.pose.center_mm, frame.pose.angles_deg,
                                               KINECT)
    np.testing.assert_allclose(angles, frame.pose.angles_deg * [1, -1, -1])
    pose = HeadPose.from_angles_deg(centre, *angles)
    zbuf = np.full(depth.shape, np.inf)
    won = rasterise(template.vertices @ pose.rotation.T + pose.center_mm, template.faces,
                    KINECT, zbuf)
    assert (mask & won).sum() / (mask | won).sum() > 0.95
    both = mask & won & (depth > 0)
    assert np.median(np.abs(depth[both] - zbuf[both])) < 2.0      # mm
