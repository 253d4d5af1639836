"""The shipped experts on the real validation split (needs ../shared/data)."""

from __future__ import annotations

from pathlib import Path

import pytest

from frogcli.evaluation import kinds as _kinds  # noqa: F401  (registers them)
from frogcli.evaluation.datasets import recognise_kind


@pytest.mark.shared_data
def test_real_folders_are_recognised(shared_data: Path) -> None:
    peds = shared_data / "peds"
    assert recognise_kind(peds / "inria-pos").name == "person-windows"
    assert recognise_kind(peds / "viper-orientation").name == "orientation-labels"


@pytest.mark.shared_data
@pytest.mark.slow
def test_default_model_on_validation_split(shared_data: Path) -> None:
    from frogcli.models.experts import OrientationExperts
    from frogcli.pipelines.train_experts import DataSection, ExpertsConfig, load_experts_data
    from frogcli.pipelines.train_experts import validate as validate_model

    config = ExpertsConfig(data=DataSection(root=str(shared_data / "peds")))
    data = load_experts_data(config)
    model = OrientationExperts.load("default")
    val = validate_model(model, data.val, data.val_negatives, 50000, config.split.seed + 1)
    assert val["miss_rate_fppw_1e-2"] <= 0.02
    assert val["miss_rate_fppw_1e-3"] <= 0.08
    assert val["miss_rate_fppw_1e-3"] < 0.75 * val["daimler_miss_rate_fppw_1e-3"]
    # mixture weights from the 8-sector χ² orientation term on HOG, signed HOG and the head,
    # with the learned term, t and a fitted for the error, trained with our INRIA annotation
    # (VIPeR crops 95.3 %, 14.9°; before the annotation 92.8 %, 16.5°; without the learned
    # term, t for the likelihood: 93.5 %, 18.3°; SVM-score weights: 84 %, 35.5°)
    assert val["orientation_accuracy4"] >= 0.93
    assert val["orientation_mae_deg"] <= 16.0
    # the annotated INRIA crops, other cameras and places: 87.6 %, 21.1° (trained on the
    # VIPeR crops alone: 47.9 %, 81.3°, the two VIPeR cameras learnt instead of the body)
    assert val["inria_orientation_accuracy4"] >= 0.8
    assert val["inria_orientation_mae_deg"] <= 28.0
