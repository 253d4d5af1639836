"""The shipped orientation experts say today what they said when the record was made.

``tests/data/shipped_outputs/experts.json`` holds P(person), the four mixture weights, the
360-bin orientation pdf, its maximum and the ML orientation of the shipped model on fixed
windows of the committed photos (``tests/record_shipped_outputs_experts.py`` made it). A
change of the code around the model must not move them: on the numpy, OpenCV and BLAS the
record was made with they are compared bit for bit. Elsewhere another CPU kernel sums the
float32 products (HOG times the SVM and term weights) in another order, so they are compared
within a tolerance a little above float32 rounding of those scores.

A retrained shipped model is a deliberate change: rerun the record script then, and only then.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from frogcli.io.artefacts import SHIPPED_MODELS
from tests.record_shipped_outputs_experts import RECORD, compute, environment, file_sha256

FIELDS = ("person_probability", "weights", "pdf", "pdf_max", "orientation_deg")
#: Off the recording's environment: scores move by float32 rounding (~1e-6 of logits of
#: tens), probabilities and weights by less than 1e-5; the pdf is the weights times
#: wrapped Gaussians of at most 0.009 a bin, so it moves by less than 1e-7.
ATOL = {"person_probability": 1e-5, "weights": 1e-5, "pdf": 1e-7, "pdf_max": 1e-7}


@pytest.fixture(scope="module")
def record() -> dict:
    return json.loads(RECORD.read_text())


@pytest.fixture(scope="module")
def now(record: dict) -> dict:
    shipped = SHIPPED_MODELS / record["model"]
    if file_sha256(shipped) != record["model_sha256"]:
        pytest.fail(f"{shipped} is not the model the record was made with: after a deliberate "
                    "retrain, rerun python -m tests.record_shipped_outputs_experts")
    return compute("default")


def test_the_same_windows(record: dict, now: dict) -> None:
    assert [s["name"] for s in now["samples"]] == [s["name"] for s in record["samples"]]
    assert len(record["samples"]) == 29


def test_shipped_experts_outputs_unchanged(record: dict, now: dict) -> None:
    exact = now["environment"] == record["environment"]
    for was, got in zip(record["samples"], now["samples"], strict=True):
        for key in FIELDS:
            expected, actual = np.asarray(was[key]), np.asarray(got[key])
            if exact:
                assert np.array_equal(actual, expected), (was["name"], key)
            elif key == "orientation_deg":
                # the argmax may step to a bin the record has within rounding of its maximum
                assert np.asarray(was["pdf"])[int(actual)] >= was["pdf_max"] - ATOL["pdf"], \
                    (was["name"], actual, expected)
            else:
                np.testing.assert_allclose(actual, expected, rtol=0, atol=ATOL[key],
                                           err_msg=was["name"])


def test_record_spans_the_outputs(record: dict) -> None:
    """The windows reach both sides of P(person) = 1/2 and every expert's weight, so a change
    of any part of the model moves some recorded number."""
    prob = np.array([s["person_probability"] for s in record["samples"]])
    weights = np.array([s["weights"] for s in record["samples"]])
    assert prob.max() > 0.7 and prob.min() < 1e-3
    assert np.all(weights.max(axis=0) > 0.9)
    assert environment().keys() == record["environment"].keys()
