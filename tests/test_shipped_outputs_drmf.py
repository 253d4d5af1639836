"""The shipped DRMF model gives, bit for bit, the outputs recorded before issue 19's split.

The outputs were recorded by ``tests/record_shipped_outputs_drmf.py`` (see it for what they
are and when to rerun it). Fitting is deterministic: the same model, image and box give the
same floats, whatever the thread count (checked with ``OMP_NUM_THREADS`` 1 and unset), so the
comparison is exact equality.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.record_shipped_outputs_drmf import OUTPUT, compute, model_sha256


@pytest.fixture(scope="module")
def outputs() -> tuple[dict, dict]:
    from frogcli.models.drmf import DEFAULT_MODEL

    recorded = json.loads(OUTPUT.read_text())
    if model_sha256(DEFAULT_MODEL) != recorded["model_sha256"]:
        pytest.fail(f"{DEFAULT_MODEL} is not the model {OUTPUT} was recorded with: after a "
                    "deliberate retraining rerun tests/record_shipped_outputs_drmf.py")
    return recorded, compute()


def _assert_same_fit(now: dict, then: dict, where: str) -> None:
    np.testing.assert_array_equal(now["points"], then["points"], err_msg=where)
    np.testing.assert_array_equal(now["pose_deg"], then["pose_deg"], err_msg=where)
    assert (now["score"], now["view"], now["n_iter"]) == \
        (then["score"], then["view"], then["n_iter"]), where


def test_fits_from_landmark_boxes_are_unchanged(outputs) -> None:
    recorded, now = outputs
    assert [f["image"] for f in now["faces"]] == [f["image"] for f in recorded["faces"]]
    assert len(now["faces"]) == 22
    for i, (face, then) in enumerate(zip(now["faces"], recorded["faces"], strict=True)):
        where = f"face {i} of {face['image']}"
        assert face["box"] == then["box"], where
        assert face["yaw_estimate_rad"] == then["yaw_estimate_rad"], where
        assert face["roll_estimate_rad"] == then["roll_estimate_rad"], where
        assert sorted(face["fits"]) == sorted(then["fits"]), where
        for fitter, fit in face["fits"].items():
            _assert_same_fit(fit, then["fits"][fitter], f"{where}, {fitter}")


def test_detections_and_their_fits_are_unchanged(outputs) -> None:
    recorded, now = outputs
    assert [d["image"] for d in now["detections"]] == \
        [d["image"] for d in recorded["detections"]]
    for det, then in zip(now["detections"], recorded["detections"], strict=True):
        np.testing.assert_array_equal(np.reshape(det["boxes"], (-1, 4)),
                                      np.reshape(then["boxes"], (-1, 4)), err_msg=det["image"])
        assert len(det["fits"]) == len(then["fits"]) > 0
        for k, (fit, fit_then) in enumerate(zip(det["fits"], then["fits"], strict=True)):
            _assert_same_fit(fit, fit_then, f"{det['image']} detection {k}")
