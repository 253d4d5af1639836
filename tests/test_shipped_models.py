"""The shipped models' real quality on held-out real data, in the default test run.

The README promises that the models ship under frogcli/resources/models/: a missing file
fails here, it does not skip; only a missing ../shared/data skips. The data are the models'
own held-out parts (never trained on), cut to a fixed subset so that each check costs a few
seconds; each bound sits between the shipped model's value on that subset and what a bad
retrain gives on it (both measured, noted beside the bound).
"""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from frogcli.io.artefacts import SHIPPED_MODELS
from tests.cli_helpers import run

pytestmark = pytest.mark.shared_data


def _shipped(name: str) -> Path:
    path = SHIPPED_MODELS / name
    assert path.is_file(), f"{path} is missing: the README promises it ships (make models)"
    return path


@pytest.fixture(scope="module")
def drmf_holdout(shared_data: Path) -> list:
    """Every second face of the DRMF's held-out split (provenance: 10 % of the source
    images of LFPW + HELEN + AFW, seed 0, 191 faces; `make models` lists them in
    out/drmf-val.txt): 96 faces."""
    from frogcli.io.landmarks import load_face_set
    from frogcli.models.drmf import is_validation

    faces = load_face_set([shared_data / "faces" / "train" / d for d in ("lfpw", "helen",
                                                                          "afw")])
    held = [r for r in faces if is_validation(r.image_path, 0.1, 0)]
    assert len(held) == 191
    return held[::2]


def test_shipped_drmf_on_held_out_faces(drmf_holdout: list) -> None:
    """Mean NME (inter-pupil) and AUC (outer eye corners, 8 %) of the shipped DRMF on 96
    held-out faces. Shipped (format 7): 5.38 % and 0.521 (5.41 % / 0.520 on all 191). The
    same model without its refinement stages and RLMS polish: 6.27 % / 0.443."""
    from frogcli.evaluation.faces import evaluate_faces
    from frogcli.models.drmf import DRMF

    _shipped("drmf-default.h5")
    model = DRMF.load("default")
    assert model.provenance_["holdout"] == {**model.provenance_["holdout"], "fraction": 0.1,
                                            "seed": 0, "n_faces": 191}
    ev = evaluate_faces(model, drmf_holdout, ["drmf"], "gt-box", "inter-pupil", 68)
    nme = ev.scores[0].summary()["nme_mean"]
    auc = ev.rescored("inter-ocular", 68).summary()["fitters"][0]["auc"]
    assert nme <= 0.0575, f"mean NME {100 * nme:.2f} % (shipped: 5.38 %)"
    assert auc >= 0.49, f"AUC {auc:.3f} (shipped: 0.521)"


def test_drmf_holdout_check_fails_without_refinement(drmf_holdout: list) -> None:
    """The bound above is one a bad model cannot meet: the shipped model with its
    refinement and polish removed (measured 6.27 %) is above it on a third of the faces."""
    from frogcli.evaluation.faces import evaluate_faces
    from frogcli.models.drmf import DRMF

    model = copy.copy(DRMF.load(_shipped("drmf-default.h5")))
    model.refiner_, model.aligned_ = None, []
    model.config = dataclasses.replace(model.config, rlms=dataclasses.replace(
        model.config.rlms, polish_sigmas_px=()))
    ev = evaluate_faces(model, drmf_holdout[::3], ["drmf"], "gt-box", "inter-pupil", 68)
    assert ev.scores[0].summary()["nme_mean"] > 0.0575


@pytest.fixture(scope="module")
def experts_holdout(shared_data: Path):
    """The experts' validation part of the real data (split by person, seeded, flipped
    copies added), as `frog train-experts` makes it: 806 people (INRIA and VIPeR),
    background images never trained on."""
    from frogcli.pipelines.train_experts import DataSection, ExpertsConfig, load_experts_data

    config = ExpertsConfig(data=DataSection(root=str(shared_data / "peds")))
    return config, load_experts_data(config)


def test_shipped_experts_on_held_out_people(experts_holdout) -> None:
    """Miss rate of the shipped experts on all 806 held-out people against 20000 windows of
    the held-out background (shipped: 4.22 % at FPPW 1e-3, 0.87 % at 1e-2; with P(person)
    from the first SVM alone: 50 % / 21 %), and orientation on every fourth labelled one:
    95 VIPeR crops (shipped 13.8 deg, 95.4 % to the quadrant; without the learned term
    16.3 deg, 92.3 %) and 73 annotated INRIA crops (18.5 deg, 89.0 %; the model trained on
    VIPeR alone gave 81 deg, 48 % on all of them)."""
    from frogcli.evaluation.detection import miss_rate_curve
    from frogcli.features.windows import sample_windows
    from frogcli.models.experts import OrientationExperts
    from frogcli.pipelines.train_experts import orientation_by_source

    config, data = experts_holdout
    model = OrientationExperts.load(_shipped("experts-default.h5"))
    people = data.val
    assert len(people) == 806
    negatives = sample_windows(data.val_negatives, 20000, model.window,
                               np.random.default_rng(config.split.seed + 1))
    curve = miss_rate_curve(model.person_probability(people.windows),
                            model.person_probability(negatives))
    assert curve.miss_at(1e-3) <= 0.06, curve.miss_at(1e-3)
    assert curve.miss_at(1e-2) <= 0.02, curve.miss_at(1e-2)
    some = people.subset(np.flatnonzero(~np.isnan(people.angles_deg))[::4])
    out = model.predict(some.windows, detail=some.detail)
    scores = orientation_by_source(out.orientation_deg, some)
    viper, inria = scores[""], scores["inria_"]
    assert (viper.n, inria.n) == (95, 73)
    assert viper.mae_deg <= 15.3 and viper.accuracy4 >= 0.93, viper
    assert inria.mae_deg <= 28.0 and inria.accuracy4 >= 0.80, inria


def test_classify_default_on_real_crops(experts_holdout, tmp_path: Path) -> None:
    """`frog classify --experts default` on held-out real files: INRIA crops and VIPeR crops
    are people, background windows are not, the VIPeR crops' orientations are right to the
    quadrant, and the numbers are the library's."""
    import cv2

    from frogcli.features.hog import to_model_window
    from frogcli.io.images import read_image
    from frogcli.models.experts import OrientationExperts

    config, data = experts_holdout
    people = data.val.subset(np.arange(len(data.val) // 2))   # the unflipped half
    inria = [config.data.folder("inria") / n for n, g in zip(people.names, people.groups,
                                                            strict=True)
             if g.startswith("inria:")][:12]
    viper_rows = [i for i, g in enumerate(people.groups)
                  if not g.startswith("inria:") and not np.isnan(people.angles_deg[i])][:12]
    viper = [config.data.folder("viper") / people.names[i] for i in viper_rows]
    background = tmp_path / "background"
    background.mkdir()
    for k, image in enumerate(data.val_negatives[:3]):
        for j in range(4):
            y, x = (image.shape[0] - 192) * j // 4, (image.shape[1] - 96) * j // 3
            cv2.imwrite(str(background / f"bg{k}{j}.png"), image[y:y + 192, x:x + 96])
    files = [*inria, *viper, *sorted(background.iterdir())]
    assert len(inria) == len(viper) == 12 and all(p.is_file() for p in files)
    result = run("classify", "--experts", "default", *files, "--json")
    assert result.exit_code == 0, result.output
    found = json.loads(result.stdout)["windows"]
    prob = np.array([w["person_probability"] for w in found])
    assert (prob[:24] > 0.5).sum() >= 22, prob[:24]
    assert (prob[24:] < 0.5).sum() >= 11, prob[24:]
    angles = np.array([w["orientation_deg"] for w in found[12:24]])
    error = np.abs((angles - people.angles_deg[viper_rows] + 180) % 360 - 180)
    assert (error < 45).sum() >= 10, error
    model = OrientationExperts.load("default")
    windows = np.stack([to_model_window(read_image(p), model.window) for p in files])
    np.testing.assert_allclose(prob, model.person_probability(windows), atol=1e-6)


#: Shipped forest on these frames: detected 95 %, yaw / pitch / roll MAE 11.5 / 6.8 / 12.6 deg,
#: centre 10.9 mm; real frame 7.2 mm off, angles at most 11.6 deg off. A forest of 3000 renders
#: with 200 tests per node (the earlier default): 95 %, 15.7 / 8.0 / 12.2 deg, 11.9 mm; real
#: frame 86.5 mm off, pitch 70.6 deg off.
HP_BOUNDS = {"detection": 0.9, "yaw": 13.5, "pitch": 7.5, "roll": 14.0, "real_centre_mm": 30.0,
             "real_angle": 20.0}


def test_shipped_headpose_forest(shared_data: Path) -> None:
    """The shipped head-pose forest (`frog train-headpose --synthetic 4500 --holdout 200`,
    the make models line) on 20 held-out renders (seed 12345, other head shapes than the
    training's) and on Fanelli's real Kinect frame at stride 8, within HP_BOUNDS."""
    from frogcli.io.biwi import KINECT, read_depth_bin, read_pose_bin
    from frogcli.models.headpose import HeadPoseForest
    from frogcli.pipelines.headpose import (
        HeadPoseConfig,
        estimate_head_pose,
        evaluate_renders,
        holdout_synth,
    )
    from frogcli.synth.depth_heads import DepthHeadsConfig, read_obj

    _shipped("headpose-default.h5")
    forest = HeadPoseForest.load("default")
    assert forest.n_trees == 10
    template = read_obj(shared_data / "headpose" / "biwi-01-template.obj")
    cfg = HeadPoseConfig(stride=8)
    s = evaluate_renders(forest, template, 20, 12345, holdout_synth(DepthHeadsConfig()), cfg)
    assert s["detection_rate"] >= HP_BOUNDS["detection"], s
    assert s["yaw_mae"] <= HP_BOUNDS["yaw"] and s["pitch_mae"] <= HP_BOUNDS["pitch"], s
    assert s["roll_mae"] <= HP_BOUNDS["roll"] and s["center_mae_mm"] <= 15.0, s
    real = shared_data / "headpose" / "fanelli-frames"
    truth = read_pose_bin(real / "frame_00100_pose.bin")
    est = estimate_head_pose(read_depth_bin(real / "frame_00100_depth.bin"), KINECT, forest,
                             cfg)
    assert est.heads, "no head on Fanelli's real frame"
    head = est.heads[0]
    assert np.linalg.norm(head.center_mm - truth.center_mm) <= HP_BOUNDS["real_centre_mm"]
    assert np.abs(head.angles_deg - truth.angles_deg).max() <= HP_BOUNDS["real_angle"], (
        head.angles_deg, truth.angles_deg)
