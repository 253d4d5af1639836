"""Orientation experts: window convention, pdf, Platt scaling, training on generated people,
artefact round trip, metrics."""

from __future__ import annotations

from pathlib import Path

import cv2
import h5py
import numpy as np
import pytest
import yaml

from frogcli.config import config_to_dict, default_config_path
from frogcli.errors import ArtefactError, ConfigError, DataError, NotFittedError
from frogcli.evaluation.detection import daimler_scores, miss_rate_curve
from frogcli.evaluation.orientation import orientation_scores
from frogcli.features.hog import (
    HogFeatures,
    HogParams,
    WindowConvention,
    inria_crop_to_window,
    tight_crop_to_window,
    to_model_window,
)
from frogcli.features.orientation import HeadHog, split_diagonals
from frogcli.features.windows import dense_hog, pyramid, sample_windows
from frogcli.models.calibration import platt_apply, platt_fit
from frogcli.models.experts import (
    CalibrationSection,
    ExpertsModelConfig,
    OrientationExperts,
    TrainSection,
    mixture_temperature,
    pdf_temperature,
    wrapped_gaussian_pdf,
)
from frogcli.pipelines.train_experts import ExpertsConfig
from frogcli.synth.people import clutter_images, person_windows

TINY = ExpertsModelConfig(train=TrainSection(C=0.1, random_negatives=600, max_rounds=1,
                                             orientation_learned_centroids=32,
                                             orientation_learned_samples=20000),
                          calibration=CalibrationSection(random_negatives=400))


@pytest.fixture(scope="module")
def tiny_model() -> OrientationExperts:
    return OrientationExperts(TINY).fit(person_windows(30, 0), clutter_images(6, 1),
                                        person_windows(12, 2), clutter_images(3, 3))


def test_shipped_yaml_equals_dataclass_defaults() -> None:
    shipped = yaml.safe_load(default_config_path("experts").read_text())
    assert shipped == config_to_dict(ExpertsConfig())


# ------------------------------------------------------------------ window convention
def test_inria_crop_gives_central_window() -> None:
    crop = np.zeros((160, 96, 3), np.uint8)
    crop[16:144, 16:80] = 200
    window = inria_crop_to_window(crop)
    assert window.shape == (128, 64, 3)
    assert window.min() == 200


def test_tight_crop_padded_to_three_quarters() -> None:
    tight = np.full((128, 48, 3), 50, np.uint8)
    window = tight_crop_to_window(tight, 0.75)
    h, w = window.shape[:2]
    assert h == 2 * w
    assert abs(128 / h - 0.75) < 0.02
    assert abs(window.shape[0] - 171) <= 1


def test_to_model_window_any_size_and_strict() -> None:
    conv = WindowConvention()
    rng = np.random.default_rng(0)
    big = rng.integers(0, 255, (400, 200, 3), dtype=np.uint8)
    assert to_model_window(big, conv).shape == (96, 48, 3)
    inria = rng.integers(0, 255, (160, 96, 3), dtype=np.uint8)
    np.testing.assert_array_equal(to_model_window(inria, conv, strict=True),
                                  to_model_window(inria[16:144, 16:80], conv))
    square = rng.integers(0, 255, (100, 100, 3), dtype=np.uint8)
    with pytest.raises(DataError, match=r"sq\.png is 100x100, not a 1:2 window"):
        to_model_window(square, conv, strict=True, name="sq.png")
    assert to_model_window(square, conv).shape == (96, 48, 3)


def test_dense_hog_matches_window_hog() -> None:
    conv = WindowConvention()
    hog = HogFeatures(conv, HogParams())
    image = clutter_images(1, 0)[0]
    level = next(pyramid(image, conv))
    dense = dense_hog(level, hog)
    x, y = level.origins[7]
    single = hog.compute([np.ascontiguousarray(image[y:y + 96, x:x + 48])])[0]
    # same window; only gradients on the window border differ (neighbours outside)
    assert np.corrcoef(dense[7], single)[0, 1] > 0.98
    assert np.corrcoef(dense[8], single)[0, 1] < np.corrcoef(dense[7], single)[0, 1]


def test_signed_hog_tells_contrast_apart() -> None:
    conv = WindowConvention()
    window = person_windows(1, 0).windows[0]
    inverted = 255 - window
    unsigned = HogFeatures(conv, HogParams()).compute(np.stack([window, inverted]))
    signed = HogFeatures(conv, HogParams(), signed=True).compute(np.stack([window, inverted]))
    assert signed.shape == (2, 3960)
    # unsigned gradients do not change when the contrast flips; signed ones do
    np.testing.assert_allclose(unsigned[0], unsigned[1], atol=1e-5)
    assert np.abs(signed[0] - signed[1]).max() > 0.05


# ------------------------------------------------------------------ pdf and calibration
def test_pdf_sums_to_one_and_peaks_at_dominant_expert() -> None:
    for k, angle in enumerate((0, 90, 180, 270)):
        w = np.full((1, 4), 0.02)
        w[0, k] = 0.94
        pdf = wrapped_gaussian_pdf(w)
        assert pdf.shape == (1, 360)
        assert pdf.sum() == pytest.approx(1.0, abs=1e-12)
        assert int(pdf.argmax()) == angle
    half = wrapped_gaussian_pdf(np.array([[0.5, 0.5, 0.0, 0.0]]))
    assert int(half.argmax()) == 45


def test_pdf_temperature_undoes_under_and_overconfidence() -> None:
    """Logits of a calibrated four-class model, scaled down (up), are sharpened (softened)."""
    from frogcli.models.experts.mixture import _wrapped_basis

    rng = np.random.default_rng(0)
    logits = rng.normal(0.0, 2.0, (4000, 4))
    p = np.exp(logits - logits.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    labels = (rng.random((4000, 1)) > np.cumsum(p, axis=1)).sum(axis=1)  # drawn from p
    angles = 90.0 * labels + rng.uniform(-20, 20, 4000)
    pdfs = _wrapped_basis(np.array([0.0, 90.0, 180.0, 270.0]), 45.0, 360)
    t_calibrated = pdf_temperature(logits, pdfs, angles)
    assert pdf_temperature(logits / 3.0, pdfs, angles) > 2.0 * t_calibrated
    assert pdf_temperature(logits * 3.0, pdfs, angles) < 0.5 * t_calibrated
    assert 0.5 < t_calibrated < 2.5


def test_error_objective_keeps_a_diagonal_on_the_diagonal() -> None:
    """Eight-sector posteriors of diagonal people leaning to one neighbour: at t = 1 the pdf's
    maximum slides towards that cardinal; the error objective sharpens them back."""
    from frogcli.models.experts import angular_difference_deg
    from frogcli.models.experts.mixture import _wrapped_basis

    rng = np.random.default_rng(1)
    n = 400
    true = 2 * rng.integers(0, 4, n) + 1  # diagonal sectors
    p = np.full((n, 8), 0.02)
    p[np.arange(n), true] = 0.56
    p[np.arange(n), (true - 1) % 8] = 0.3
    p[np.arange(n), (true + 1) % 8] = 0.02
    logits = np.log(p / p.sum(axis=1, keepdims=True))
    angles = 45.0 * true
    pdfs = split_diagonals(8) @ _wrapped_basis(np.array([0.0, 90.0, 180.0, 270.0]), 45.0, 360)

    def error(t: float) -> float:
        z = np.exp(t * logits)
        return float(angular_difference_deg(((z / z.sum(1, keepdims=True)) @ pdfs)
                                            .argmax(axis=1).astype(float), angles).mean())

    t_error = pdf_temperature(logits, pdfs, angles, objective="error")
    assert t_error > 2.0 * pdf_temperature(logits, pdfs, angles)
    assert error(1.0) > 10.0 and error(t_error) < 5.0
    with pytest.raises(ValueError, match="objective"):
        pdf_temperature(logits, pdfs, angles, objective="mse")


def test_mixture_temperature_weighs_the_informative_term() -> None:
    rng = np.random.default_rng(2)
    labels = rng.integers(0, 4, 600)
    informative = rng.normal(0, 1, (600, 4))
    informative[np.arange(600), labels] += 3.0
    noise = rng.normal(0, 1, (600, 4))
    pdfs = _basis4()
    angles = 90.0 * labels
    for objective in ("error", "likelihood"):
        _, a = mixture_temperature(informative, noise, pdfs, angles, objective=objective)
        assert a <= 0.1  # noise earns (almost) no weight
        _, a = mixture_temperature(noise, informative, pdfs, angles, objective=objective)
        assert a == 0.5  # the grid's largest weight of the second term


def _basis4() -> np.ndarray:
    from frogcli.models.experts.mixture import _wrapped_basis

    return _wrapped_basis(np.array([0.0, 90.0, 180.0, 270.0]), 45.0, 360)


def test_shipped_term_weights_carry_the_fitted_temperature() -> None:
    """The orientation coefficients the shipped model predicts with are (1 - a) t I for the
    HOG term and a/2 t I for each learned box, with t and a the values training fitted and
    recorded in the artefact's metrics (read from the file, not through the loader)."""
    import json

    from frogcli.io.artefacts import SHIPPED_MODELS

    with h5py.File(SHIPPED_MODELS / "experts-default.h5") as h5:
        metrics = json.loads(h5.attrs["metrics"])
    model = OrientationExperts.load("default")
    coef = model.orient_coef_
    t, a = coef[0, 0] + 2 * coef[0, 8], 2 * coef[0, 8] / (coef[0, 0] + 2 * coef[0, 8])
    assert t == pytest.approx(metrics["orientation_temperature"], rel=1e-9)
    assert a == pytest.approx(metrics["orientation_learned_weight"], rel=1e-9, abs=1e-12)
    assert 0.5 <= t <= 16.0 and 0.0 <= a <= 0.5 and len(model.learned_) == 2
    assert (model.term_temperature_, model.learned_weight_) == pytest.approx((t, a))
    np.testing.assert_allclose(coef, np.hstack(
        [(1 - a) * t * np.eye(8)] + [a / 2 * t * np.eye(8)] * 2), atol=1e-12)


def test_platt_recovers_known_sigmoid() -> None:
    rng = np.random.default_rng(0)
    scores = rng.normal(0, 2, 20000)
    a_true, b_true = -1.5, 0.4
    labels = rng.random(scores.size) < platt_apply(scores, a_true, b_true)
    a, b = platt_fit(scores, labels)
    assert a == pytest.approx(a_true, abs=0.08)
    assert b == pytest.approx(b_true, abs=0.08)
    with pytest.raises(DataError, match="both classes"):
        platt_fit(scores, np.zeros(scores.size, bool))


def test_miss_rate_curve_on_known_scores() -> None:
    neg = np.arange(1000, dtype=float)            # 0..999
    pos = np.array([998.5, 995.5, 990.5, 500.0])  # above 1, 4, 9 and 499 negatives
    curve = miss_rate_curve(pos, neg)
    assert curve.miss_at(1e-3) == pytest.approx(0.75)   # only the first one at <= 1 FP
    assert curve.miss_at(1e-2) == pytest.approx(0.25)   # 9 FP allowed -> three found
    assert 0 < curve.auc() < 1


def test_orientation_scores() -> None:
    true = np.array([0, 90, 180, 270, 45])
    pred = np.array([10, 90, 0, 270, 90])
    s = orientation_scores(pred, true)
    assert s.mae_deg == pytest.approx((10 + 0 + 180 + 0 + 45) / 5)
    assert s.accuracy4 == pytest.approx(3 / 4)
    assert s.accuracy8 == pytest.approx(3 / 5)
    assert s.confusion8.sum() == 5


def test_daimler_bias_is_added() -> None:
    x = np.zeros((1, 1980), np.float32)

    assert daimler_scores(x)[0] == pytest.approx(
        float(np.ravel(cv2.HOGDescriptor_getDaimlerPeopleDetector())[-1]))


# ------------------------------------------------------------------ training
def test_tiny_model_separates_people_from_clutter(tiny_model: OrientationExperts) -> None:
    test_people = person_windows(15, 4)
    negs = sample_windows(clutter_images(3, 5), 300, tiny_model.window,
                          np.random.default_rng(6))
    p_pos = tiny_model.person_probability(list(test_people.windows))
    p_neg = tiny_model.person_probability(negs)
    assert np.mean(p_pos > 0.5) > 0.9
    assert np.mean(p_neg > 0.5) < 0.05


def test_tiny_model_reads_orientation(tiny_model: OrientationExperts) -> None:
    test_people = person_windows(15, 4)
    out = tiny_model.predict(test_people.windows)
    scores = orientation_scores(out.orientation_deg, test_people.angles_deg)
    assert scores.accuracy4 > 0.75
    pdf = tiny_model.orientation_pdf(test_people.windows)
    assert pdf.shape == (60, 360)
    np.testing.assert_allclose(pdf.sum(axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(out.weights.sum(axis=1), 1.0, atol=1e-9)


def test_same_seed_same_weights(tiny_model: OrientationExperts) -> None:
    again = OrientationExperts(TINY).fit(person_windows(30, 0), clutter_images(6, 1),
                                         person_windows(12, 2), clutter_images(3, 3))
    np.testing.assert_array_equal(again.coef_, tiny_model.coef_)
    np.testing.assert_array_equal(again.orient_coef_, tiny_model.orient_coef_)
    np.testing.assert_array_equal(again.term_coef_, tiny_model.term_coef_)
    assert len(again.learned_) == len(tiny_model.learned_) == 2
    for a, b, ca, cb in zip(again.learned_, tiny_model.learned_, again.learned_coef_,
                            tiny_model.learned_coef_, strict=True):
        np.testing.assert_array_equal(a.centroids, b.centroids)
        np.testing.assert_array_equal(ca, cb)


def test_experts_calibrated_weights_without_term() -> None:
    config = ExpertsModelConfig(
        train=TrainSection(C=0.1, random_negatives=600, max_rounds=1, orientation_term=False),
        calibration=CalibrationSection(random_negatives=400, weights="experts"))
    model = OrientationExperts(config).fit(person_windows(30, 0), clutter_images(6, 1),
                                           person_windows(12, 2), clutter_images(3, 3))
    assert model.term_coef_ is None
    assert list(model.orient_rows_) == [0, 1, 2, 3]
    out = model.predict(person_windows(15, 4).windows)
    assert out.weights.shape == (60, 4)


def test_term_weights_need_the_term() -> None:
    config = ExpertsModelConfig(
        train=TrainSection(random_negatives=300, max_rounds=0, orientation_term=False),
        calibration=CalibrationSection(random_negatives=200, weights="term"))
    with pytest.raises(ConfigError, match="orientation_term"):
        OrientationExperts(config).fit(person_windows(12, 0), clutter_images(2, 1),
                                       person_windows(8, 2), clutter_images(2, 3))


def test_learned_term_needs_term_weights() -> None:
    config = ExpertsModelConfig(
        train=TrainSection(random_negatives=300, max_rounds=0),
        calibration=CalibrationSection(random_negatives=200, weights="experts"))
    with pytest.raises(ConfigError, match="orientation_learned"):
        OrientationExperts(config).fit(person_windows(12, 0), clutter_images(2, 1),
                                       person_windows(8, 2), clutter_images(2, 3))
    with pytest.raises(ConfigError, match=r"orientation_learned_\*: box \(0.5"):
        TrainSection(orientation_learned_boxes=((0.5, 0.0, 0.2, 1.0),))
    with pytest.raises(ConfigError, match="orientation_objective"):
        TrainSection(orientation_objective="mse")


def test_unfitted_model_says_so() -> None:
    with pytest.raises(NotFittedError, match="not trained"):
        OrientationExperts().person_probability([np.zeros((96, 48, 3), np.uint8)])


# ------------------------------------------------------------------ artefact
def test_artefact_round_trip(tiny_model: OrientationExperts, tmp_path: Path) -> None:
    path = tmp_path / "experts.h5"
    tiny_model.save(path, provenance={"data": "synthetic"})
    loaded = OrientationExperts.load(path)
    windows = person_windows(3, 9).windows
    np.testing.assert_allclose(loaded.orientation_pdf(windows),
                               tiny_model.orientation_pdf(windows), atol=1e-12)
    np.testing.assert_allclose(loaded.person_probability(windows),
                               tiny_model.person_probability(windows), atol=1e-12)
    assert loaded.window == tiny_model.window
    assert loaded.config.hog == tiny_model.config.hog
    assert loaded.metrics_["bootstrap_rounds"] == 1
    raw = 1980 + 3960 + HeadHog().n_features + 48
    assert loaded.orientation_signed_ and loaded.term_head_ and loaded.term_map_ == "chi2"
    assert loaded.term_detail_ == tiny_model.term_detail_ == 2
    assert loaded.term_map_steps_ == tiny_model.term_map_steps_ == 3
    assert loaded.term_coef_.shape == (8, 5 * raw) and loaded.term_dims_ == raw
    np.testing.assert_array_equal(loaded.orient_split_, split_diagonals(8))
    assert [d.params for d in loaded.learned_] == [d.params for d in tiny_model.learned_]
    assert loaded.learned_weight_ == tiny_model.learned_weight_
    assert loaded.learned_dims_ == 2 * (4 * 8 + 8 * 4) * 32
    with h5py.File(path) as h5:
        assert h5.attrs["frog_format"] == "orientation-experts"
        assert h5.attrs["window_person_fraction"] == 0.75


def test_learned_term_of_the_wrong_size_is_refused(tiny_model: OrientationExperts,
                                                   tmp_path: Path) -> None:
    path = tmp_path / "experts.h5"
    tiny_model.save(path)
    with h5py.File(path, "r+") as h5:
        coef = h5["learned/1/coef"][:, :-5]
        del h5["learned/1/coef"]
        h5["learned/1/coef"] = coef
    with pytest.raises(ArtefactError, match="learned term has 2043 weights per class"):
        OrientationExperts.load(path)


def test_a_file_without_a_layout_attribute_is_incomplete(tiny_model: OrientationExperts,
                                                         tmp_path: Path) -> None:
    """Format 5 always writes the term's layout: a file without one is refused, not read
    with a guess."""
    path = tmp_path / "experts.h5"
    tiny_model.save(path)
    with h5py.File(path, "r+") as h5:
        del h5.attrs["orientation_map_steps"]
    with pytest.raises(ArtefactError, match=r"incomplete.*orientation_map_steps.*retrain with "
                                            r"frog train-experts"):
        OrientationExperts.load(path)


def test_orientation_term_reads_the_source_window_at_twice_the_size(
        tiny_model: OrientationExperts) -> None:
    """The head blocks see the input resampled to 96×192, not the 48×96 window upsampled;
    precomputed detail windows give the same result as the source windows."""
    rng = np.random.default_rng(4)
    sources = [cv2.add(cv2.resize(w, (96, 192), interpolation=cv2.INTER_CUBIC),
                       rng.integers(0, 40, (192, 96, 3), dtype=np.uint8))
               for w in person_windows(4, 11).windows]
    detail = tiny_model.detail_windows(sources)
    assert detail.shape == (len(sources), 192, 96, 3)
    np.testing.assert_array_equal(detail[0], sources[0])  # already at the detail size
    model_windows = tiny_model.prepare(sources)
    from_sources = tiny_model.predict(sources)
    from_both = tiny_model.predict(model_windows, detail=detail)
    np.testing.assert_allclose(from_both.pdf, from_sources.pdf, atol=1e-12)
    upsampled = tiny_model.predict(model_windows)  # the fine texture is gone
    assert not np.allclose(upsampled.weights, from_sources.weights, atol=1e-6)
    np.testing.assert_allclose(upsampled.person_probability, from_sources.person_probability,
                               atol=1e-12)  # P(person) reads the 48×96 window only


def test_person_windows_keep_their_detail_windows(tmp_path: Path) -> None:
    from frogcli.io.peds import PersonWindows, read_orientation_crops

    rng = np.random.default_rng(0)
    rows = ["file,person_id,camera,orientation_deg"]
    for i, angle in enumerate((0, 90, 135)):
        cv2.imwrite(str(tmp_path / f"p{i}.png"), rng.integers(0, 255, (128, 48, 3), np.uint8))
        rows.append(f"p{i}.png,{i},1,{angle}")
    (tmp_path / "labels.csv").write_text("\n".join(rows) + "\n")
    plain = read_orientation_crops(tmp_path, WindowConvention())
    crops = read_orientation_crops(tmp_path, WindowConvention(), detail=2)
    assert plain.detail is None and crops.detail.shape == (3, 192, 96, 3)
    np.testing.assert_array_equal(crops.windows, plain.windows)
    both = PersonWindows.concat([crops.subset(np.array([0, 2])), crops.flipped()])
    assert both.detail.shape == (5, 192, 96, 3)
    np.testing.assert_array_equal(both.detail[2], crops.detail[0, :, ::-1])
    np.testing.assert_array_equal(both.angles_deg, [0, 135, 0, 270, 225])
    assert PersonWindows.concat([crops, plain]).detail is None


def test_person_probability_skips_the_orientation_term(tiny_model: OrientationExperts) -> None:
    windows = np.concatenate([person_windows(3, 5).windows,
                              sample_windows(clutter_images(2, 6), 20, tiny_model.window,
                                             np.random.default_rng(0))])
    np.testing.assert_allclose(tiny_model.person_probability(windows),
                               tiny_model.predict(windows).person_probability, atol=1e-12)
    assert tiny_model.features(windows, orientation=False).shape[1] == 1980


def test_an_empty_batch_gives_empty_outputs(tiny_model: OrientationExperts) -> None:
    """No windows (a frame without regions of interest): empty arrays of the right widths,
    through the chunked term (head blocks, chi2 map) as for any batch."""
    out = tiny_model.predict([])
    assert out.person_probability.shape == out.orientation_deg.shape == (0,)
    assert out.weights.shape == (0, 4) and out.pdf.shape == (0, 360)
    assert tiny_model.person_probability([]).shape == (0,)
    assert tiny_model.orientation_pdf(np.zeros((0, 96, 48, 3), np.uint8)).shape == (0, 360)


def test_load_rejects_other_format(tmp_path: Path) -> None:
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as h5:
        h5.attrs["frog_format"] = "stereo-rig"
        h5.attrs["frog_format_version"] = 1
    with pytest.raises(ArtefactError, match="is a 'stereo-rig' artefact, expected "
                                            "'orientation-experts'"):
        OrientationExperts.load(path)


def test_default_model_ships_and_loads() -> None:
    model = OrientationExperts.load("default")
    assert model.coef_.shape == (5, 1980)
    assert model.term_head_ and model.term_map_steps_ == 3
    assert model.term_coef_.shape == (8, 5 * model.term_dims_)
    assert model.provenance_["fit_viper"] > 0


def test_inria_groups_by_source_image() -> None:
    from frogcli.io.peds import inria_group

    assert inria_group("crop001001a.png") == inria_group("crop001001c.png")
    assert inria_group("person_044a.png") == inria_group("person_044c.png") == "inria:person_044"
    assert inria_group("crop_000606c.png") != inria_group("crop000606c.png")
    assert inria_group("person.png") == "inria:person"


def test_bootstrapping_stops_when_false_positives_stop_falling() -> None:
    config = ExpertsModelConfig(
        train=TrainSection(C=0.1, random_negatives=300, max_rounds=6, min_fp_drop=0.99),
        calibration=CalibrationSection(random_negatives=200))
    model = OrientationExperts(config).fit(person_windows(12, 0), clutter_images(4, 1),
                                           person_windows(8, 2), clutter_images(2, 3))
    history = model.metrics_["hard_negatives_per_round"]
    assert history[0] > 0
    assert len(history) <= 2      # a 99 % drop is never reached: at most one more round
    assert model.metrics_["bootstrap_rounds"] == len(history) - (history[-1] == 0)
