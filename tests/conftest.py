"""Shared fixtures: the shipped sample pairs, the shared real data (skipped when absent)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SAMPLE_PAIRS = REPO / "data" / "samples" / "calib-opencv"


def shared_data_root() -> Path:
    env = os.environ.get("FROG_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    root = shared_data_root()
    if not root.is_dir():
        pytest.skip(f"shared data not found at {root} (set FROG_SHARED_DATA)")
    return root


@pytest.fixture(scope="session")
def sample_pairs() -> Path:
    return SAMPLE_PAIRS


@pytest.fixture
def sample_copy(tmp_path: Path) -> Path:
    """A writable copy of five sample pairs."""
    out = tmp_path / "pairs"
    out.mkdir()
    for i in ("01", "02", "03", "04", "05"):
        for side in ("left", "right"):
            shutil.copy(SAMPLE_PAIRS / f"{side}{i}.jpg", out / f"{side}{i}.jpg")
    return out


@pytest.fixture(scope="session")
def sample_calibration(tmp_path_factory: pytest.TempPathFactory):
    """The sample pairs calibrated once with the default config (a CalibrationRun)."""
    from frogcli.geometry.calibration import CalibrateConfig
    from frogcli.pipelines.calibrate import calibrate_folder

    return calibrate_folder(SAMPLE_PAIRS, (9, 6), 0.025, CalibrateConfig())
