"""Calibration recovers known cameras from rendered chessboard pairs (with image noise)."""

from pathlib import Path

import numpy as np
import pytest

from frogcli.geometry.calibration import CalibrateConfig
from frogcli.pipelines.calibrate import calibrate_folder
from frogcli.synth.chessboard import default_rig, render_stereo_set, write_stereo_set


@pytest.fixture(scope="module", params=["pinhole", "fisheye"])
def synthetic(request, tmp_path_factory: pytest.TempPathFactory):
    truth = default_rig(request.param)
    folder = tmp_path_factory.mktemp(f"synthetic-{request.param}")
    write_stereo_set(render_stereo_set(truth, 12, noise_sigma=2.0, seed=3), folder)
    run = calibrate_folder(folder, (9, 6), 0.025, CalibrateConfig())
    return truth, run


def test_picks_the_true_model(synthetic) -> None:
    truth, run = synthetic
    assert run.result.rig.model == truth.model
    assert run.result.pairs_found == 12


def test_recovers_focal_lengths(synthetic) -> None:
    truth, run = synthetic
    rig = run.result.rig
    for K, K_true in ((rig.K1, truth.K1), (rig.K2, truth.K2)):
        assert K[0, 0] == pytest.approx(K_true[0, 0], rel=0.005)
        assert K[1, 1] == pytest.approx(K_true[1, 1], rel=0.005)
        assert K[0, 2] == pytest.approx(K_true[0, 2], abs=2.0)
        assert K[1, 2] == pytest.approx(K_true[1, 2], abs=2.0)


def test_recovers_baseline_and_rotation(synthetic) -> None:
    truth, run = synthetic
    rig = run.result.rig
    assert rig.baseline == pytest.approx(float(np.linalg.norm(truth.T)), rel=0.005)
    angle = np.degrees(np.arccos(np.clip((np.trace(rig.R @ truth.R.T) - 1) / 2, -1, 1)))
    assert angle < 0.1


def test_rectifies_to_subpixel_rows(synthetic) -> None:
    _, run = synthetic
    rig = run.result.rig
    assert rig.rectified_dy_rms < 0.1
    assert rig.rms_stereo < 0.15
    assert not rig.views_rejected


def test_forced_model_is_used(tmp_path: Path) -> None:
    truth = default_rig("pinhole")
    write_stereo_set(render_stereo_set(truth, 6, seed=5), tmp_path)
    config = CalibrateConfig()
    from dataclasses import replace

    config = replace(config, model=replace(config.model, candidates=("rational",)))
    run = calibrate_folder(tmp_path, (9, 6), 0.025, config)
    assert run.result.rig.distortion == "rational" and len(run.result.rig.D1) == 8
    assert run.result.cv_errors == {}  # a forced model is not cross-validated
