"""Fanelli's original trees through our features, voting, clustering and mean shift: his frame
gives his numbers (the issue's faithful run of the C++ at stride 8)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from frogcli.errors import DataError
from frogcli.io.biwi import KINECT, read_depth_bin, read_pose_bin
from frogcli.models.headpose import HeadPoseForest
from frogcli.pipelines.headpose import HeadPoseConfig, estimate_head_pose
from frogcli.pipelines.headpose.estimate import _OpenCvRng


@pytest.fixture(scope="module")
def fanelli(shared_data: Path) -> tuple[HeadPoseForest, np.ndarray, object]:
    root = shared_data / "headpose"
    forest = HeadPoseForest.from_fanelli(root / "fanelli-forest")
    depth = read_depth_bin(root / "fanelli-frames" / "frame_00100_depth.bin")
    truth = read_pose_bin(root / "fanelli-frames" / "frame_00100_pose.bin")
    return forest, depth, truth


@pytest.mark.shared_data
def test_fanelli_trees_read(fanelli) -> None:
    forest = fanelli[0]
    assert forest.n_trees == 10 and forest.patch_size == (80, 80)
    # first split of tree 0 as printed in new_000.tree: "0 1 0 -8036 0 25 15 19 30 11 70 25 2"
    root = forest.roots_[0]
    assert forest.threshold_[root] == -8036
    np.testing.assert_array_equal(forest.rects_[root], [25, 15, 19, 30, 11, 70, 25, 2])
    assert ((forest.left_ >= 0) == (forest.leaf_ < 0)).all()
    assert forest.p_head_.min() >= 0 and forest.p_head_.max() <= 1


@pytest.mark.shared_data
def test_fanelli_frame_00100_at_stride_8(fanelli) -> None:
    forest, depth, truth = fanelli
    # Fanelli's config.txt: stride 8, MAX_distance 1300 mm, Head_Threshold 400
    result = estimate_head_pose(depth, KINECT, forest, HeadPoseConfig(
        stride=8, max_depth_mm=1300.0, head_threshold=400.0))
    assert len(result.heads) == 1
    head = result.heads[0]
    np.testing.assert_allclose(head.angles_deg, [-25.27, 16.60, -3.48], atol=0.006)
    assert head.n_votes == 224
    assert abs(np.linalg.norm(head.center_mm - truth.center_mm) - 2.9) < 0.05
    # and the truth it is compared with: −26.45 / 19.15 / 6.16
    np.testing.assert_allclose(truth.angles_deg, [-26.45, 19.15, 6.16], atol=0.006)


def test_opencv_rng_draws_as_cv_randu() -> None:
    """The mean-shift seeds: cv::RNG(100).fill(UNIFORM, 0, n), also for powers of two."""
    rng = _OpenCvRng(100)
    cv2.setRNGSeed(100)
    for n in (224, 256, 1, 7, 64, 512, 1000):
        ours = rng.uniform_ints(8, n)
        theirs = np.zeros((8, 1), np.int32)
        cv2.randu(theirs, 0, n)
        assert ours == theirs.ravel().tolist(), n


def test_fanelli_tree_errors(tmp_path: Path) -> None:
    (tmp_path / "new_000.tree").write_text("80 80\n0 1 0 -8036 0 25 15 19 30 11 70 25 2\n"
                                           "1 0 1 1 93.8 -15 -15 42 5 -20 2\n")
    with pytest.raises(DataError, match=r"new_000\.tree: the tree ends before all its nodes"):
        HeadPoseForest.from_fanelli(tmp_path, n_trees=1)
    (tmp_path / "new_000.tree").write_text("80 80\n0 1 0 -8036 0 25 15 19\n")
    with pytest.raises(DataError, match=r"new_000.tree:2: not a split"):
        HeadPoseForest.from_fanelli(tmp_path, n_trees=1)
    with pytest.raises(DataError, match=r"holds no new_NNN\.tree"):
        HeadPoseForest.from_fanelli(tmp_path / "nothing")


@pytest.mark.shared_data
def test_tree_cascade_keeps_every_vote(fanelli) -> None:
    """Dropping patches that cannot reach mean p(head) 0.9 changes no vote."""
    from frogcli.features.depth import Integrals
    from frogcli.pipelines.headpose import cast_votes, patch_grid
    from frogcli.pipelines.headpose.estimate import _cascade

    forest, depth, _ = fanelli
    z = depth.astype(np.float64)
    integrals = Integrals(cv2.integral(z)[None],
                          cv2.integral((z > 0).astype(np.uint8), sdepth=cv2.CV_64F)[None])
    y0, x0 = patch_grid(z, 80, 80, 6)
    keep = z[y0 + 40, x0 + 40] > 0
    y0, x0 = y0[keep], x0[keep]
    full = forest.apply(integrals, y0, x0)
    patch, leaves = _cascade(forest, integrals, y0, x0, 0.9)
    assert patch.size < 0.5 * y0.size                      # most patches are dropped early
    np.testing.assert_array_equal(leaves, full[patch])
    cfg = HeadPoseConfig()
    centres = np.zeros((y0.size, 3))
    all_votes, _ = cast_votes(full, forest, centres, cfg)
    kept_votes, _ = cast_votes(leaves, forest, centres[patch], cfg)
    np.testing.assert_array_equal(all_votes, kept_votes)
    assert len(all_votes) > 100
